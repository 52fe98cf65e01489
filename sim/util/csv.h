#pragma once
// One reader for the delimited text files crowdgail reads: trajectory and chart CSVs, the
// reproduce tables and the training log (comma-separated), ETH/UCY annotations (separated
// by blanks). The text is split into lines at '\n' (a '\r' before it is part of the line
// ending); a UTF-8 byte-order mark at the start is skipped; blank lines are skipped but
// counted. Each field carries its 1-based byte column, so callers report bad values at
// "FILE:LINE:COLUMN". Fields are not quoted: no file crowdgail reads quotes one. A line
// longer than kMaxLineBytes or with more than kMaxFields fields is an InputError, so a
// hostile file cannot make the reader allocate without bound.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace cg {

/// A field of a line: its text without the blanks around it, and where it starts.
struct CsvField {
  std::string_view text;
  int column = 1;  ///< 1-based byte column of its first non-blank byte (of the field, when all blank).
};

class CsvReader {
 public:
  /// Delimiter meaning "runs of spaces, tabs and CRs": no field is ever empty.
  static constexpr char kBlankRuns = ' ';
  static constexpr std::size_t kMaxLineBytes = std::size_t{1} << 20;
  static constexpr std::size_t kMaxFields = 4096;

  /// Reads `text` (which must outlive the reader); `path` names it in messages.
  /// `delimiter`: one byte (',' for CSV; fields are trimmed of spaces and tabs), or kBlankRuns.
  CsvReader(std::string_view text, std::string path, char delimiter = ',');

  /// Moves to the next line that is not blank and splits it; false at the end of the text.
  bool next();
  /// The current line's fields (at least one).
  const std::vector<CsvField>& fields() const { return fields_; }
  /// The current line without its line ending.
  std::string_view line_text() const { return line_text_; }
  /// 1-based number of the current line; after the end, of the last line read.
  int line() const { return line_; }
  /// The column just past the current line's last byte (where a missing field would be).
  int end_column() const { return static_cast<int>(line_text_.size()) + 1; }
  /// The line the text ends on: its last line, or the one after it when the text ends in a
  /// newline (1 for an empty text).
  int end_line() const;
  const std::string& path() const { return path_; }

  /// Throws InputError at path:line():column.
  [[noreturn]] void fail(int column, const std::string& message) const;

 private:
  void split();

  std::string_view text_;
  std::string path_;
  char delimiter_;
  std::size_t pos_ = 0;
  int line_ = 0;
  std::string_view line_text_;
  std::vector<CsvField> fields_;
};

}  // namespace cg

#include "sim/util/csv.h"

#include <algorithm>

#include "sim/util/errors.h"

namespace cg {

CsvReader::CsvReader(std::string_view text, std::string path, char delimiter)
    : text_(text), path_(std::move(path)), delimiter_(delimiter) {
  if (text_.starts_with("\xEF\xBB\xBF")) text_.remove_prefix(3);
}

bool CsvReader::next() {
  const std::string_view blanks = delimiter_ == kBlankRuns ? " \t\r" : " \t";
  while (pos_ < text_.size()) {
    std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos) end = text_.size();
    line_text_ = text_.substr(pos_, end - pos_);
    pos_ = end + 1;
    ++line_;
    if (!line_text_.empty() && line_text_.back() == '\r') line_text_.remove_suffix(1);
    if (line_text_.find_first_not_of(blanks) == std::string_view::npos) continue;
    if (line_text_.size() > kMaxLineBytes)
      fail(static_cast<int>(kMaxLineBytes) + 1, "line is " + std::to_string(line_text_.size()) +
                                                    " bytes long; at most " + std::to_string(kMaxLineBytes) +
                                                    " are allowed");
    split();
    return true;
  }
  fields_.clear();
  line_text_ = {};
  return false;
}

void CsvReader::split() {
  const std::string_view line = line_text_;
  fields_.clear();
  auto add = [&](std::string_view text, std::size_t at) {
    if (fields_.size() == kMaxFields)
      fail(static_cast<int>(at) + 1, "line has more than " + std::to_string(kMaxFields) + " fields; at most " +
                                         std::to_string(kMaxFields) + " are allowed");
    fields_.push_back({text, static_cast<int>(at) + 1});
  };
  auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
  if (delimiter_ == kBlankRuns) {
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && blank(line[i])) ++i;
      if (i >= line.size()) break;
      const std::size_t start = i;
      while (i < line.size() && !blank(line[i])) ++i;
      add(line.substr(start, i - start), start);
    }
    return;
  }
  auto trimmed = [](char c) { return c == ' ' || c == '\t'; };
  std::size_t start = 0;
  while (true) {
    std::size_t end = line.find(delimiter_, start);
    if (end == std::string_view::npos) end = line.size();
    std::size_t b = start, e = end;
    while (b < e && trimmed(line[b])) ++b;
    while (e > b && trimmed(line[e - 1])) --e;
    add(line.substr(b, e - b), b < end ? b : start);
    if (end == line.size()) break;
    start = end + 1;
  }
}

int CsvReader::end_line() const { return static_cast<int>(std::count(text_.begin(), text_.end(), '\n')) + 1; }

void CsvReader::fail(int column, const std::string& message) const {
  throw InputError({path_, line_, column}, message);
}

}  // namespace cg

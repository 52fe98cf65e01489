#pragma once
// Errors in user input (scene files, trajectory CSVs, checkpoints, flags). Internal
// invariants are asserts; anything a user can get wrong is an InputError whose message
// reads "FILE:LINE:COLUMN: what is wrong; what is allowed". The CLI prints it and exits 2.
#include <stdexcept>
#include <string>

namespace cg {

/// A position in an input file; line and column count from 1, 0 means "unknown".
struct SourcePos {
  std::string file;
  int line = 0;
  int column = 0;
  /// "FILE:LINE:COLUMN", "FILE:LINE" or "FILE" depending on what is known.
  std::string str() const;
};

class InputError : public std::runtime_error {
 public:
  InputError(const SourcePos& where, const std::string& message);
  const SourcePos& where() const { return where_; }
  /// The message without the position prefix.
  const std::string& message() const { return message_; }

 private:
  SourcePos where_;
  std::string message_;
};

}  // namespace cg

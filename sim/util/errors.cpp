#include "sim/util/errors.h"

namespace cg {

std::string SourcePos::str() const {
  std::string s = file.empty() ? std::string("<input>") : file;
  if (line > 0) {
    s.push_back(':');
    s.append(std::to_string(line));
    if (column > 0) {
      s.push_back(':');
      s.append(std::to_string(column));
    }
  }
  return s;
}

InputError::InputError(const SourcePos& where, const std::string& message)
    : std::runtime_error(where.str() + ": " + message), where_(where), message_(message) {}

}  // namespace cg

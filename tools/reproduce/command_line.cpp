// Shell-quoted command lines for the report (command_line.h).
#include "tools/reproduce/command_line.h"

#include <cstdio>

namespace cg::reproduce {

std::string quote(const std::string& s) {
  if (s.find_first_of(" \t'\"$\\") == std::string::npos) return s;
  std::string r = "'";
  for (char c : s) r += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return r + "'";
}

CommandLine& CommandLine::arg(const std::string& value) {
  text_.append(" ").append(quote(value));
  return *this;
}

CommandLine& CommandLine::opt(const std::string& flag, const std::string& value) {
  text_.append(" ").append(flag).append(" ").append(quote(value));
  return *this;
}

CommandLine& CommandLine::opt_int(const std::string& flag, long long value) {
  text_.append(" ").append(flag).append(" ").append(std::to_string(value));
  return *this;
}

CommandLine& CommandLine::opt_real(const std::string& flag, double value) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", value);
  text_.append(" ").append(flag).append(" ").append(buf);
  return *this;
}

CommandLine& CommandLine::flag(const std::string& flag, bool on) {
  if (on) text_.append(" ").append(flag);
  return *this;
}

CommandLine& CommandLine::comment(const std::string& text) {
  text_.append("   # ").append(text);
  return *this;
}

}  // namespace cg::reproduce

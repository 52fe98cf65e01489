#pragma once
// One `crowdgail` command as the report lists it ("The equivalent commands"): arguments
// are shell-quoted where they need it, so every line can be pasted into a shell. The stages
// build these from the same request structs that drive their work (stages.h).
#include <string>
#include <utility>

namespace cg::reproduce {

/// `s` as one shell word: unchanged when it holds no blank, quote, `$` or `\`, else in
/// single quotes.
std::string quote(const std::string& s);

class CommandLine {
 public:
  /// `command`: the program and subcommand, e.g. "crowdgail eval".
  explicit CommandLine(std::string command) : text_(std::move(command)) {}
  /// A positional argument.
  CommandLine& arg(const std::string& value);
  /// `--flag VALUE`.
  CommandLine& opt(const std::string& flag, const std::string& value);
  CommandLine& opt_int(const std::string& flag, long long value);
  /// `--flag VALUE` with VALUE printed by %g.
  CommandLine& opt_real(const std::string& flag, double value);
  /// `--flag` when `on`.
  CommandLine& flag(const std::string& flag, bool on = true);
  /// A shell comment after the command ("   # text").
  CommandLine& comment(const std::string& text);
  const std::string& str() const { return text_; }

 private:
  std::string text_;
};

}  // namespace cg::reproduce

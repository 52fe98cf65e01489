// plan.json and done.json of a reproduce folder (tools/reproduce/folder_state.h).
#include "tools/reproduce/folder_state.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "sim/util/errors.h"

namespace cg::reproduce {

using json = nlohmann::json;

Plan parse_plan(std::string_view text, const std::string& path) {
  const json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  const std::string fix = "; delete it to start this folder afresh, or give another --out";
  if (j.is_discarded() || !j.is_object()) throw InputError({path}, "not a JSON object" + fix);
  Plan plan;
  const auto mode = j.find("mode");
  if (mode == j.end() || !mode->is_string() || (*mode != "quick" && *mode != "full"))
    throw InputError({path}, "\"mode\" must be \"quick\" or \"full\"" + fix);
  plan.mode = mode->get<std::string>();
  const auto scale = j.find("budget_scale");
  if (scale == j.end() || !scale->is_number() || !std::isfinite(scale->get<double>()) || scale->get<double>() <= 0)
    throw InputError({path}, "\"budget_scale\" must be a finite number > 0" + fix);
  plan.budget_scale = scale->get<double>();
  return plan;
}

std::optional<json> parse_done(std::string_view text) {
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) return std::nullopt;
  const auto has = [&](const char* key, bool (json::*is)() const noexcept) {
    const auto it = j.find(key);
    return it != j.end() && ((*it).*is)();
  };
  for (const char* key : {"seed", "steps_budget", "bc_epochs", "iterations", "env_steps"})
    if (!has(key, &json::is_number_integer)) return std::nullopt;
  for (const char* key : {"wall_seconds", "last_success_rate"})
    if (!has(key, &json::is_number)) return std::nullopt;
  if (!has("algo", &json::is_string) || !has("resumed", &json::is_boolean)) return std::nullopt;
  // The scaled counts other than bc_epochs (required above) are optional: integers when present.
  for (const char* key : kScaledCountKeys)
    if (j.contains(key) && !has(key, &json::is_number_integer)) return std::nullopt;
  // int fields must fit the int they are read into.
  const auto fits_int = [&](const char* key) {
    if (!j.contains(key)) return true;
    const json& v = j[key];
    return v.is_number_unsigned() ? v.get<std::uint64_t>() <= INT32_MAX
                                  : (v.get<std::int64_t>() >= INT32_MIN && v.get<std::int64_t>() <= INT32_MAX);
  };
  for (const char* key : {"seed", "iterations"})
    if (!fits_int(key)) return std::nullopt;
  for (const char* key : kScaledCountKeys)
    if (!fits_int(key)) return std::nullopt;
  return j;
}

std::optional<json> parse_sgan_done(std::string_view text) {
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) return std::nullopt;
  const auto it = j.find("iterations"), wall = j.find("wall_seconds");
  if (it == j.end() || !it->is_number_integer() || wall == j.end() || !wall->is_number()) return std::nullopt;
  return j;
}

FolderLock::FolderLock(const std::string& dir) {
  const std::string path = dir + "/.lock";
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw InputError({path}, std::string("cannot open the folder's lock file: ") + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    char holder[32] = {};
    const ssize_t n = ::pread(fd_, holder, sizeof holder - 1, 0);
    ::close(fd_);
    fd_ = -1;
    std::string pid = n > 0 ? std::string(holder, static_cast<std::size_t>(n)) : "?";
    while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
    throw InputError({path}, "another crowdgail reproduce (pid " + pid +
                                 ") is writing into this folder; wait for it to finish or give another --out");
  }
  const std::string me = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, me.data(), me.size(), 0) != static_cast<ssize_t>(me.size())) {
    // The pid is only for the message; the lock itself holds.
  }
}

FolderLock::~FolderLock() {
  if (fd_ >= 0) ::close(fd_);  // releases the flock
}

}  // namespace cg::reproduce

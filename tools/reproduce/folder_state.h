#pragma once
// The state files a `crowdgail reproduce` folder keeps between runs and reads back on a
// rerun: plan.json (the protocol the folder was started with) and each model's done.json
// (its training finished). They may have been edited or damaged since, so both are read as
// outside bytes: every field used is type-checked here, never at its use.
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace cg::reproduce {

/// plan.json: what a rerun must match to continue the folder.
struct Plan {
  std::string mode;         ///< "quick" or "full".
  double budget_scale = 1;  ///< > 0, finite.
};

/// Parses plan.json's text; throws InputError naming `path` unless it is a JSON object with
/// "mode" ("quick" or "full") and a finite "budget_scale" > 0.
Plan parse_plan(std::string_view text, const std::string& path);

/// The done.json keys of the counts --budget-scale multiplies besides the step budget
/// (stage_train.cpp's kScaledCounts, in this order). "bc_epochs" is in every done.json; the
/// others are written since they scale too, so an older done.json may lack them.
inline constexpr const char* kScaledCountKeys[] = {"bc_epochs",    "scene_episodes", "ppo_epochs",   "value_epochs",
                                                   "disc_updates", "dagger_rounds",  "dagger_epochs"};

/// done.json: a JSON object whose "algo" is a string, "seed", "steps_budget", "bc_epochs",
/// "iterations" and "env_steps" are integers, "wall_seconds" and "last_success_rate" are
/// numbers and "resumed" is a boolean; std::nullopt for anything else (the model is then
/// trained again, its done.json rewritten).
std::optional<nlohmann::json> parse_done(std::string_view text);

/// A Social-GAN model's done.json (the social-gan stage): a JSON object whose "iterations" is an
/// integer and "wall_seconds" a number; std::nullopt for anything else (the model is trained
/// again).
std::optional<nlohmann::json> parse_sgan_done(std::string_view text);

/// Holds DIR/.lock (flock, exclusive) while a run writes into DIR; the kernel releases it when
/// the process ends, however (SIGKILL included), so a stale lock never blocks a rerun. A second
/// run on the same folder throws InputError naming the lock file and the holder's pid.
class FolderLock {
 public:
  explicit FolderLock(const std::string& dir);
  ~FolderLock();
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace cg::reproduce

// Stage 2 of `crowdgail reproduce`: every variant trained at every training seed (stages.h).
#include <algorithm>
#include <cmath>

#include "learning/config.h"
#include "learning/policy.h"
#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "tools/reproduce/command_line.h"
#include "tools/reproduce/folder_state.h"
#include "tools/reproduce/stages.h"

namespace cg::reproduce {
namespace {

/// done.json with every field checked (folder_state.h); nullopt: train the model again.
std::optional<json> read_done(const fs::path& p) {
  const auto text = read_text(p);
  return text ? parse_done(*text) : std::nullopt;
}

/// A count --budget-scale multiplies besides the step budget (scaled_config): its done.json
/// key, its TOML key, and whether the command's comment names it for `algo` (PPO's epochs mean
/// nothing to TRPO, its value epochs nothing to PPO).
struct ScaledCount {
  const char* done_key;
  const char* toml_key;
  int learn::TrainConfig::*count;
  bool (*used)(const learn::TrainConfig&);
  bool scaled_only_when_used;  ///< the DAgger counts: a configuration without DAgger keeps its own
};

bool always(const learn::TrainConfig&) { return true; }
bool ppo(const learn::TrainConfig& c) { return !c.uses_trpo(); }
bool trpo(const learn::TrainConfig& c) { return c.uses_trpo(); }
bool dagger(const learn::TrainConfig& c) { return c.dagger_rounds > 0; }

constexpr ScaledCount kScaledCounts[] = {
    // done.json keys: folder_state.h's kScaledCountKeys
    {kScaledCountKeys[0], "bc.epochs", &learn::TrainConfig::bc_epochs, always, false},
    {kScaledCountKeys[1], "episode.scene_episodes", &learn::TrainConfig::scene_episodes, always, false},
    {kScaledCountKeys[2], "ppo.epochs", &learn::TrainConfig::epochs, ppo, false},
    {kScaledCountKeys[3], "trpo.value_epochs", &learn::TrainConfig::value_epochs, trpo, false},
    {kScaledCountKeys[4], "disc.updates", &learn::TrainConfig::disc_updates, always, false},
    {kScaledCountKeys[5], "bc.dagger_rounds", &learn::TrainConfig::dagger_rounds, dagger, true},
    {kScaledCountKeys[6], "bc.dagger_epochs", &learn::TrainConfig::dagger_epochs, dagger, true},
};
static_assert(std::size(kScaledCounts) == std::size(kScaledCountKeys), "one done.json key per scaled count");

}  // namespace

std::string model_dir(const Run& run, const std::string& algo, int seed) {
  return run.path("models/" + algo + "/seed_" + std::to_string(seed));
}

learn::TrainConfig scaled_config(const Run& run, learn::TrainConfig c, int seed) {
  c.seed = static_cast<std::uint64_t>(seed);
  // --budget-scale scales the env-step budget, the BC epochs, the scene episodes a joint
  // (CrowdGAIL) iteration collects and the passes an iteration's update makes over its batch
  // (PPO epochs, TRPO value epochs, discriminator passes) and the DAgger warm start's rounds
  // and passes per round, each at least 1 when any. A run at
  // 0.001 then costs about one rollout pass, not one whole iteration's updates (the tests'
  // tiny runs spent 3/4 of their training time in those).
  const auto scaled = [&](int n) { return std::max(1, static_cast<int>(std::lround(n * run.opt.budget_scale))); };
  // The DAgger counts only for a configuration that runs DAgger (the others keep their
  // config.toml and done.json as before).
  for (const ScaledCount& k : kScaledCounts)
    if (c.*k.count > 0 && (!k.scaled_only_when_used || k.used(c))) c.*k.count = scaled(c.*k.count);
  return c;
}

learn::TrainRequest train_request(const Run& run, const Variant& v, int seed) {
  learn::TrainRequest r;
  r.config = scaled_config(run, learn::default_config(learn::parse_algo(v.algo)), seed);
  r.steps_override = static_cast<long>(std::llround(static_cast<double>(r.config.total_steps) * run.opt.budget_scale));
  r.scene_path = run.scene_path;
  r.demos_path = run.train_csv;
  r.out_dir = model_dir(run, v.algo, seed);
  r.threads = run.opt.threads;
  r.progress = run.opt.progress;
  return r;
}

std::string command(const learn::TrainRequest& r) { return command(r, learn::default_config(r.config.algo)); }

std::string command(const learn::TrainRequest& r, const learn::TrainConfig& defaults) {
  CommandLine c("crowdgail train");
  c.opt("--algo", learn::to_string(r.config.algo))
      .opt("--scene", r.scene_path)
      .opt("--demos", r.demos_path)
      .opt("--out", r.out_dir)
      .opt_int("--steps", r.steps_override)
      .opt_int("--seed", static_cast<long long>(r.config.seed))
      .opt_int("--threads", r.threads);
  std::string changed;
  for (const ScaledCount& k : kScaledCounts)
    if (k.used(r.config) && r.config.*k.count != defaults.*k.count)
      changed += (changed.empty() ? "" : ", ") + std::string(k.toml_key) + " = " + std::to_string(r.config.*k.count);
  if (!changed.empty()) c.opt("--config", r.out_dir + "/config.toml").comment(changed);
  return c.str();
}

void train_model(Run& run, const Variant& v, int seed) {
  const learn::TrainRequest r = train_request(run, v, seed);
  if (auto j = train_model(run, r, std::string("train ") + v.algo + " seed " + std::to_string(seed),
                           learn::default_config(r.config.algo)))
    run.training.push_back(*j);
}

std::optional<json> train_model(Run& run, learn::TrainRequest r, const std::string& name,
                                const learn::TrainConfig& defaults) {
  run.commands.push_back(command(r, defaults));
  const std::string out = r.out_dir;
  const fs::path done = fs::path(out) / "done.json";
  const std::string algo = learn::to_string(r.config.algo);
  const int seed = static_cast<int>(r.config.seed);
  stage(
      run, name,
      [&] {
        const auto j = read_done(done);
        if (!j || j->value("steps_budget", -2L) != r.steps_override) return false;
        // A field missing from an older done.json was the configuration's default then
        // (parse_done already refuses one without bc_epochs).
        const learn::TrainConfig base = learn::default_config(r.config.algo);
        for (const ScaledCount& k : kScaledCounts)
          if (j->value(k.done_key, base.*k.count) != r.config.*k.count) return false;
        try {
          return learn::NavPolicy::load(out + "/model.ckpt").algo() == r.config.algo;
        } catch (const std::exception&) {
          return false;
        }
      },
      [&] {
        std::error_code ec;
        r.resume = fs::is_regular_file(fs::path(out) / "state.ckpt", ec) &&
                   fs::is_regular_file(fs::path(out) / "config.toml", ec);
        learn::TrainSummary s;
        try {
          s = learn::train(r);
        } catch (const InputError& e) {
          if (!r.resume) throw;
          run.say("could not resume " + out + " (" + e.what() + "); training from the start");
          r.resume = false;
          s = learn::train(r);
        }
        if (s.interrupted) return;  // checkpoint saved; the next run resumes it
        json j{{"algo", algo},
               {"seed", seed},
               {"steps_budget", r.steps_override},
               {"iterations", s.iterations},
               {"env_steps", s.env_steps},
               {"wall_seconds", s.wall_seconds},
               {"last_success_rate", s.last_success_rate},
               {"resumed", r.resume}};
        for (const ScaledCount& k : kScaledCounts) j[k.done_key] = r.config.*k.count;
        write_file_atomic(done.string(), j.dump(2) + "\n");
      });
  return read_done(done);
}

}  // namespace cg::reproduce

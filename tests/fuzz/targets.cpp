// Fuzz target bodies (tests/fuzz/targets.h). Readers that take a path get their bytes through
// a file of this process (fuzz_file_path), the way the CLI gives them.
#include "targets.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>

#include "../temp_dir.h"
#include "learning/config.h"
#include "learning/nn/checkpoint.h"
#include "learning/policy.h"
#include "render/figure.h"
#include "sim/eval/eth_ucy.h"
#include "sim/scene.h"
#include "sim/trajectory.h"
#include "sim/util/errors.h"
#include "tools/reproduce/folder_state.h"

namespace cg::fuzz {
namespace {

/// The bytes as a file with extension `ext`, in this process's scratch folder (removed at exit).
std::string as_file(std::string_view bytes, const char* ext) {
  static const std::filesystem::path dir = cg::test::fresh_dir("fuzz");
  const std::string path = (dir / (std::string("input") + ext)).string();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("fuzz harness: cannot write " + path);
  return path;
}

[[noreturn]] void finding(const std::string& what) { throw Finding(what); }

/// Runs `read`; an InputError must start with "PATH:" or "PATH " (its position prefix), any
/// other exception is a finding.
template <class F>
void expect(const std::string& path, F&& read) {
  try {
    read();
  } catch (const InputError& e) {
    const std::string msg = e.what();
    if (msg.rfind(path, 0) != 0 || msg.size() <= path.size() || (msg[path.size()] != ':' && msg[path.size()] != ' '))
      finding("InputError not starting with the file name '" + path + "': " + msg);
  } catch (const Finding&) {
    throw;
  } catch (const std::exception& e) {
    finding(std::string("exception other than InputError: ") + e.what());
  } catch (...) {
    finding("a non-standard exception");
  }
}

void check(bool ok, const std::string& what) {
  if (!ok) finding("a value that fails validation: " + what);
}

void fuzz_scene(std::string_view bytes) {
  const std::string path = "fuzz.toml";
  expect(path, [&] {
    const Scene s = parse_scene(bytes, path);
    check(std::isfinite(s.time_step) && s.time_step > 0 && std::isfinite(s.time_limit) && s.time_limit > 0 &&
              s.substeps >= 1,
          "time_step, time_limit, substeps");
    // What every command does next with a scene: its agents for an episode.
    for (const AgentDef& a : resolve_agents(s, 0)) {
      check(std::isfinite(a.start.x) && std::isfinite(a.start.y) && std::isfinite(a.goal.x) &&
                std::isfinite(a.goal.y) && a.radius > 0 && std::isfinite(a.radius) && std::isfinite(a.v_pref),
            "an agent with a non-finite or non-positive field");
    }
  });
}

void fuzz_config(std::string_view bytes) {
  const std::string path = "fuzz_config.toml";
  expect(path, [&] {
    learn::TrainConfig cfg = learn::default_config(learn::Algo::MemoryGail);
    learn::apply_config_text(std::string(bytes), path, cfg);
    // The resolved config is written beside the model and read back on --resume.
    learn::TrainConfig again = learn::default_config(learn::Algo::MemoryGail);
    learn::apply_config_text(learn::to_toml(cfg), "resolved.toml", again);
    check(learn::to_toml(again) == learn::to_toml(cfg), "to_toml does not read back identically");
  });
}

void fuzz_trajectory(std::string_view bytes) {
  const std::string path = "fuzz.csv";
  expect(path, [&] {
    const TrajectorySet set = parse_trajectory_csv(std::string(bytes), path);
    for (const AgentTrajectory& a : set.trajectories) {
      check(!a.points.empty(), "an empty trajectory");
      for (std::size_t i = 1; i < a.points.size(); ++i)
        check(a.points[i - 1].step < a.points[i].step, "steps not sorted");
    }
    // Written and read back, the set is the same bytes.
    const std::string text = format_trajectory_csv(set);
    check(format_trajectory_csv(parse_trajectory_csv(text, "written.csv")) == text, "write/read round trip");
  });
}

void fuzz_eth_ucy(std::string_view bytes) {
  const std::string path = "fuzz.txt";
  expect(path, [&] {
    const EthUcyFile f = parse_eth_ucy(bytes, path);
    for (const EthUcyRow& r : f.rows)
      check(
          std::isfinite(r.frame) && std::isfinite(r.ped) && std::isfinite(r.position.x) && std::isfinite(r.position.y),
          "a non-finite row");
    // The three uses of a file: import, Social-GAN windows, per-track windows.
    import_eth_ucy({f}, ImportOptions{});
    sgan_windows(f);
    track_windows(f);
  });
}

void fuzz_checkpoint(std::string_view bytes) {
  const std::string path = as_file(bytes, ".ckpt");
  expect(path, [&] { nn::load_checkpoint(path); });
  // A model checkpoint: the architecture in its header, then the parameters.
  expect(path, [&] { learn::NavPolicy::load(path); });
}

void fuzz_chart(std::string_view bytes) {
  const std::string path = as_file(bytes, ".csv");
  expect(path, [&] {
    for (const render::ChartBar& b : render::read_chart_csv(path))
      check(!b.method.empty() && !b.metric.empty() && std::isfinite(b.mean) && std::isfinite(b.std) && b.std >= 0,
            "a bar with an empty name or a bad number");
  });
}

void fuzz_plan(std::string_view bytes) {
  const std::string path = "out/plan.json";
  expect(path, [&] {
    const reproduce::Plan p = reproduce::parse_plan(bytes, path);
    check((p.mode == "quick" || p.mode == "full") && std::isfinite(p.budget_scale) && p.budget_scale > 0, "a bad plan");
  });
}

void fuzz_done(std::string_view bytes) {
  expect("done.json", [&] {
    const auto j = reproduce::parse_done(bytes);
    if (!j) return;
    // What the report reads from it, each with its type.
    (void)j->value("algo", std::string());
    (void)j->value("seed", 0);
    (void)j->value("steps_budget", 0L);
    (void)j->value("bc_epochs", 0);
    (void)j->value("iterations", 0);
    (void)j->value("env_steps", 0L);
    (void)j->value("wall_seconds", 0.0);
    (void)j->value("last_success_rate", 0.0);
    (void)j->value("resumed", false);
  });
  expect("done.json", [&] {  // the same bytes as a Social-GAN model's done.json
    const auto j = reproduce::parse_sgan_done(bytes);
    if (!j) return;
    (void)j->value("iterations", 0L);  // what the social-gan stage reads from it
    (void)j->value("wall_seconds", 0.0);
  });
}

}  // namespace

const std::vector<Target>& targets() {
  static const std::vector<Target> all = {
      {"scene", fuzz_scene},
      {"config", fuzz_config},
      {"trajectory", fuzz_trajectory},
      {"eth_ucy", fuzz_eth_ucy},
      {"checkpoint", fuzz_checkpoint},
      {"chart", fuzz_chart},
      {"plan", fuzz_plan},
      {"done", fuzz_done},
  };
  return all;
}

const Target* find_target(std::string_view name) {
  for (const Target& t : targets())
    if (name == t.name) return &t;
  return nullptr;
}

}  // namespace cg::fuzz

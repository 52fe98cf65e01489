// Stage 1 of `crowdgail reproduce`: ORCA demonstrations and test cases (stages.h).
#include "sim/episode.h"
#include "sim/util/atomic_file.h"
#include "tools/reproduce/command_line.h"
#include "tools/reproduce/stages.h"

namespace cg::reproduce {
namespace {

bool demos_ok(const std::string& path, int first, int count) {
  const auto set = read_trajectories(path);
  if (!set) return false;
  std::vector<int> want(count);
  for (int k = 0; k < count; ++k) want[k] = first + k;
  return set->episodes() == want;
}

}  // namespace

std::string command(const DemoRequest& r) {
  return CommandLine("crowdgail expert")
      .opt("--scene", r.scene_path)
      .opt_int("--episodes", r.episodes)
      .opt_int("--seed", r.first_seed)
      .opt("--out", r.out)
      .opt("--json", r.json)
      .opt_int("--threads", r.threads)
      .str();
}

void demonstrations(Run& run, const std::string& name, const DemoRequest& r) {
  run.commands.push_back(command(r));
  stage(
      run, name, [&] { return demos_ok(r.out, r.first_seed, r.episodes) && read_json(r.json).has_value(); },
      [&] {
        const auto results =
            run_episodes(run.scene, static_cast<std::uint64_t>(r.first_seed), r.episodes, {}, r.threads);
        write_trajectory_csv(r.out, merge_trajectories(results));
        json j = summarize(results).to_json();
        j["scene"] = run.scene.name;
        j["first_seed"] = r.first_seed;
        j["policy"] = nullptr;
        write_file_atomic(r.json, j.dump(2) + "\n");
      });
}

}  // namespace cg::reproduce

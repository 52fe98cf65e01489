// Stage 7 of `crowdgail reproduce`: report.md (stages.h).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <thread>

#include "sim/util/atomic_file.h"
#include "tools/reproduce/stages.h"

namespace cg::reproduce {
namespace {

std::string first_cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      const auto c = line.find(':');
      return c == std::string::npos ? line : line.substr(c + 2);
    }
  return "unknown CPU";
}

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  double a = 0, b = 0, c = 0;
  if (!(in >> a >> b >> c)) return "unknown";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.2f %.2f %.2f", a, b, c);
  return buf;
}

std::string budgets_md(const Run& run) {
  std::ostringstream o;
  o << "| model | env steps (budget) | BC epochs | iterations | env steps (done) | wall time | last training success "
       "|\n"
       "|---|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& j : run.training) {
    // A model trained without GAIL iterations (BC, CrowdGAIL's DAgger) has no training walks to rate.
    char buf[64] = "—";
    if (j.value("iterations", 0) > 0) std::snprintf(buf, sizeof buf, "%.2f", j.value("last_success_rate", 0.0));
    o << "| " << j.value("algo", std::string()) << " seed " << j.value("seed", 0) << " | "
      << j.value("steps_budget", 0L) << " | " << j.value("bc_epochs", 0) << " | " << j.value("iterations", 0) << " | "
      << j.value("env_steps", 0L) << " | " << secs(j.value("wall_seconds", 0.0)) << " | " << buf << " |\n";
  }
  return o.str();
}

std::string timings_md(const Run& run) {
  std::ostringstream o;
  o << "| stage | wall time (when computed) | this invocation |\n|---|---:|---|\n";
  double total = 0;
  std::map<std::string, double> by_kind;
  for (const std::string& s : run.timings.order()) {
    const double t = run.timings.seconds(s);
    if (std::isfinite(t)) total += t;
    o << "| " << s << " | " << (std::isfinite(t) ? secs(t) : "—") << " | " << run.timings.status(s) << " |\n";
    const std::string kind = s.rfind("train", 0) == 0     ? "training"
                             : s.rfind("eval", 0) == 0    ? "evaluation"
                             : s.rfind("eth_ucy", 0) == 0 ? "ETH/UCY"
                             : s.rfind("human", 0) == 0   ? "human-likeness"
                             : s.rfind("social_gan", 0) == 0 ? "Social-GAN on ETH/UCY"
                             : s.rfind("figure", 0) == 0  ? "figures"
                                                          : "demonstrations";
    if (std::isfinite(t)) by_kind[kind] += t;
  }
  o << "| **all stages** | **" << secs(total) << "** | |\n\n";
  for (const auto& [k, v] : by_kind) o << "- " << k << ": " << secs(v) << "\n";
  return o.str();
}

}  // namespace

void write_report(Run& run, const Tables& t, const FigureList& figs) {
  const double wall = std::chrono::duration<double>(Clock::now() - run.started).count();
  std::ostringstream o;
  o << "# crowdgail reproduce: " << (run.opt.quick ? "--quick" : "full") << " run\n\n";
  o << "- command: `" << command_line(run.opt) << "`\n";
  o << "- finished: " << now_utc() << "; this invocation took " << secs(wall) << " of wall time\n";
  o << "- machine: " << first_cpu_model() << ", " << std::thread::hardware_concurrency()
    << " hardware threads, load average at the end " << load_average() << " (the machine is shared)\n";
  o << "- threads: " << run.opt.threads << "; budget scale " << run.opt.budget_scale << "\n";
  o << "- scene: `" << run.rel(run.scene_path) << "` (" << run.scene.name << ", time step " << run.scene.time_step
    << " s, time limit " << run.scene.time_limit << " s)\n";
  o << "- demonstrations: ORCA, scene seeds " << kTrainFirstSeed << ".." << kTrainFirstSeed + kEpisodes - 1
    << " (`demos/train.csv`); test cases: seeds " << kTestFirstSeed << ".." << kTestFirstSeed + kEpisodes - 1
    << " (`demos/test.csv`, " << run.test.trajectories.size() << " trajectories)\n";
  o << "- training seeds: ";
  for (std::size_t i = 0; i < run.training_seeds.size(); ++i) o << (i ? ", " : "") << run.training_seeds[i];
  o << "; evaluation: " << kEvalRollouts << " stochastic samples averaged per step (the paper's protocol), sample seed "
    << kEvalSeed
    << "; CrowdGAIL and MemoryGAIL --joint run every agent learned, the others one learned agent among "
       "replayed neighbours\n";
  for (const auto& n : run.notes) o << "- note: " << n << "\n";
  o << "\nStatistics: `mean ± std across test cases (± std across training seeds)`, population standard deviations; "
       "rates are means over seeds. See docs/reproduce.md.\n";

  o << "\n## Table 1: success rate (`table1.csv`, `table1.md`)\n\n" << t.table1_md;
  o << "\n## Figure 3: ADE / FDE, GAIL-TRPO vs GAIL-PPO vs baselines (`figure3.csv`)\n\n" << t.figure3_md;
  o << "\n## Figure 4: ablation (`figure4.csv`)\n\n" << t.figure4_md;
  o << "\n## Social awareness: CrowdGAIL with and without neighbours (`social.csv`)\n\n" << t.social_md;
  o << "\n## Every metric, every method (circle crossing)\n\n" << t.metrics_md;
  if (!run.eth.empty()) {
    o << "\n## Real pedestrians: goal-conditioned navigation on ETH/UCY (`eth_ucy.csv`)\n\n";
    o << "Test recording `" << run.eth_info.value("test_scene", std::string()) << "` (leave-one-scene-out test split), "
      << run.eth_info.value("episodes", 0) << " windows of " << run.eth_info.value("window_s", 0.0) << " s, "
      << run.eth_info.value("trajectories", 0) << " pedestrians (" << run.eth_info.value("entering_late", 0)
      << " enter after their window's first frame), radius " << run.eth_info.value("radius_m", 0.0) << " m, scene `"
      << run.eth_info.value("scene", std::string())
      << "`. Each pedestrian starts at its first position with its last as goal among the others replayed; ADE/FDE "
         "are against the real track. The learned models are zero-shot: trained on circle crossing (0.25 s), run "
         "at 0.4 s among real people.\n\n"
      << t.eth_md << "\n"
      << t.eth_metrics_md;
  }
  if (!t.human_md.empty()) {
    o << "\n## Human-likeness: the goal protocol on held-out ETH/UCY scenes (`human_likeness.csv`, "
         "`human_likeness.md`)\n\n"
      << "Per scene (`human/SCENE/`): ORCA and social force calibrated on its train people (picked on val), every "
         "learned variant trained on its train people with the scene-adapted defaults, all scored on its test "
         "people; the variant with the lowest val ADE is the chosen one. The real people's own contact rate "
         "(`real_contact_rate`) is the floor every method's is judged against.\n\n"
      << t.human_md;
  }
  if (!t.sgan_eth_md.empty())
    o << "\n## Social-GAN on ETH/UCY, beside the published table (`social_gan.csv`, `social_gan.md`)\n\n"
      << t.sgan_eth_md;
  if (!figs.empty()) {
    o << "\n## Figures\n\n";
    for (const auto& [png, title] : figs) {
      std::error_code ec;
      if (fs::is_regular_file(run.dir / png, ec)) o << "![" << title << "](" << png << ")\n\n";
      else o << "- " << title << ": not drawn\n";
    }
  }
  o << "\n## Training budgets\n\n" << budgets_md(run);
  o << "\n## Wall time per stage\n\n" << timings_md(run);
  o << "\n## The equivalent commands\n\nEach stage is the same computation as these `crowdgail` commands (same "
       "functions, seeds and files); `STEM_items.csv` (per-case metrics) and the tables are written by reproduce "
       "only.\n\n```sh\n";
  for (const auto& c : run.commands) o << c << "\n";
  o << "```\n";
  o << "\n## Files\n\n- `demos/`: demonstrations and test cases (+ expert summaries)\n- `models/ALGO/seed_S/`: "
       "config.toml, model.ckpt, state.ckpt, train_log.csv, done.json\n- `eval/METHOD/`: STEM.json (crowdgail eval "
       "JSON), STEM_items.csv (per test case), STEM_rollout.csv (trajectories)\n- `eth_ucy/`: imported.csv, test.csv "
       "and eval/ (when the dataset is present)\n";
  if (!run.human.empty())
    o << "- `human/SCENE/`: train.csv, test.csv, calibrated/, models/, eval/KEY/ (test.json, test_rollout.csv, "
         "val.json), tracks/ (the tracks figure's rows)\n";
  if (!run.sgan_eth.empty())
    o << "- `social_gan/SCENE/ALGO/`: seed_S/ (model.ckpt, state.ckpt, train_log.csv, done.json), test.json "
         "(crowdgail eval --protocol sgan)\n";
  o << "- `plan.json`, `timings.json`: the protocol and stage times\n";
  write_file_atomic(run.path("report.md"), o.str());
}

}  // namespace cg::reproduce

// MPI (sim/util/ranks.h, docs/scaling.md): `mpirun -np N crowdgail ...` writes the bytes one
// process writes, for expert, eval (baseline and model), train (with and without gradient
// chunks) and reproduce; and the byte encoding the ranks exchange gives back every field of
// an episode's result.
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "temp_dir.h"
#include "cli_util.h"
#include "sim/distributed.h"
#include "sim/episode.h"
#include "sim/scene.h"

namespace fs = std::filesystem;
using cg::test::run_cli;
using cg::test::slurp;

namespace {

const std::string kScenes = CROWDGAIL_SCENES_DIR;

fs::path fresh_dir(const std::string& name) { return cg::test::fresh_dir("mpi_" + name); }

/// `crowdgail ARGS` on `ranks` MPI ranks (0: a plain process, no launcher); its exit status.
int run_ranks(int ranks, const std::string& args, const fs::path& log) {
  if (ranks == 0) return run_cli(args, log.string());
  const std::string cmd = std::string(CROWDGAIL_MPIEXEC) + " --oversubscribe --allow-run-as-root -np " +
                          std::to_string(ranks) + " " + CROWDGAIL_BIN + " " + args + " >" + log.string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

/// The train log without its wall-clock columns (wall_s, steps_per_s, ped_traj_per_s).
std::string log_without_clock(const fs::path& p) {
  std::ifstream in(p);
  std::string line, out;
  std::vector<bool> keep;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    for (std::size_t from = 0;;) {
      const std::size_t to = line.find(',', from);
      cells.push_back(line.substr(from, to == std::string::npos ? std::string::npos : to - from));
      if (to == std::string::npos) break;
      from = to + 1;
    }
    if (keep.empty())
      for (const auto& c : cells) keep.push_back(c != "wall_s" && c != "steps_per_s" && c != "ped_traj_per_s");
    for (std::size_t k = 0; k < cells.size() && k < keep.size(); ++k)
      if (keep[k]) out += cells[k] + ",";
    out += "\n";
  }
  return out;
}

}  // namespace

TEST_CASE("the encoding between ranks gives back every field of an episode's result") {
  const cg::Scene scene = cg::load_scene(kScenes + "/crowdnav_circle_crossing.toml");
  cg::EpisodeResult found;
  for (std::uint64_t seed = 1000; seed < 1100 && found.audit.collisions.empty(); ++seed)
    found = cg::run_episode(scene, seed);
  REQUIRE_FALSE(found.audit.collisions.empty());  // a robot collision: audit events to carry
  found.contacts.push_back({3, 0.75, 0, 2, 0.01});  // kinematic physics resolves none: one by hand
  cg::ByteWriter w;
  w(found);
  const std::string bytes = w.take();
  cg::ByteReader r(bytes);
  cg::EpisodeResult back;
  r(back);
  CHECK(r.done());
  CHECK(back.episode == found.episode);
  CHECK(back.steps == found.steps);
  CHECK(back.contacts == found.contacts);
  CHECK(back.audit.collisions == found.audit.collisions);
  CHECK(back.audit.comfort_violations == found.audit.comfort_violations);
  REQUIRE(back.agents.size() == found.agents.size());
  for (std::size_t k = 0; k < back.agents.size(); ++k) {
    CHECK(back.agents[k].role == found.agents[k].role);
    CHECK(back.agents[k].outcome == found.agents[k].outcome);
    CHECK(back.agents[k].time_to_goal == found.agents[k].time_to_goal);
  }
  const std::string csv = cg::format_trajectory_csv(cg::merge_trajectories(std::span(&found, 1)));
  CHECK(cg::format_trajectory_csv(cg::merge_trajectories(std::span(&back, 1))) == csv);
  const std::string truncated = bytes.substr(0, bytes.size() - 1);
  cg::ByteReader short_read(truncated);
  CHECK_THROWS(short_read(back));
}

TEST_CASE("mpirun -np 2 and 3: expert and eval write the bytes one process writes") {
  const fs::path d = fresh_dir("expert");
  for (int ranks : {0, 2, 3}) {
    const fs::path o = d / std::to_string(ranks);
    fs::create_directories(o);
    REQUIRE(run_ranks(ranks,
                      "expert --scene " + kScenes + "/crowdnav_circle_crossing.toml --episodes 41 --seed 1000 " +
                          "--threads 1 --out " + (o / "cn.csv").string() + " --json " + (o / "cn.json").string(),
                      o / "expert.log") == 0);
    REQUIRE(run_ranks(ranks,
                      "eval --baseline straight_line --scene " + kScenes + "/circle_crossing.toml --demos " +
                          (d / "0" / "cn.csv").string() + " --json " + (o / "eval.json").string() + " --out " +
                          (o / "eval.csv").string(),
                      o / "eval.log") == 0);
  }
  for (const char* f : {"cn.csv", "cn.json", "eval.json", "eval.csv"}) {
    CAPTURE(f);
    const std::string one = slurp(d / "0" / f);
    CHECK(one.size() > 100);
    CHECK(slurp(d / "2" / f) == one);
    CHECK(slurp(d / "3" / f) == one);
  }
  // stdout names the output file: the same apart from the folder.
  CHECK(slurp(d / "2" / "expert.log").size() == slurp(d / "0" / "expert.log").size());
}

TEST_CASE("mpirun -np 2: train (data-parallel rollouts) gives the one-process model, bit for bit") {
  const fs::path d = fresh_dir("train");
  std::ofstream(d / "tiny.toml") << "[train]\nsteps_per_iter = 128\ncheckpoint_every = 1\n"
                                    "[network]\npolicy_hidden = [8]\nlstm_hidden = 8\ndisc_hidden = [8]\n"
                                    "[bc]\nepochs = 2\n";
  const std::string demos = std::string(CROWDGAIL_TESTS_DIR) + "/data/learn/tiny_demos.csv";
  for (int ranks : {0, 2}) {
    const fs::path m = d / (ranks == 0 ? "m0" : "m2");
    REQUIRE(run_ranks(ranks,
                      "train --algo crowdgail --scene " + kScenes + "/circle_crossing.toml --demos " + demos +
                          " --config " + (d / "tiny.toml").string() + " --steps 384 --seed 3 --threads 1 --quiet " +
                          "--out " + m.string(),
                      d / ("train" + std::to_string(ranks) + ".log")) == 0);
    REQUIRE(run_ranks(ranks,
                      "eval --model " + m.string() + " --scene " + kScenes + "/circle_crossing.toml --demos " + demos +
                          " --rollouts 2 --seed 5 --threads 1 --json " + (m / "eval.json").string(),
                      d / ("eval" + std::to_string(ranks) + ".log")) == 0);
  }
  const std::string model = slurp(d / "m0" / "model.ckpt");
  REQUIRE(model.size() > 100);
  CHECK(slurp(d / "m2" / "model.ckpt") == model);
  CHECK(slurp(d / "m2" / "config.toml") == slurp(d / "m0" / "config.toml"));
  CHECK(log_without_clock(d / "m2" / "train_log.csv") == log_without_clock(d / "m0" / "train_log.csv"));
  CHECK(slurp(d / "m2" / "eval.json") == slurp(d / "m0" / "eval.json"));
}

TEST_CASE("mpirun -np 2: CrowdGAIL's DAgger warm start (its default) gives the one-process rounds, bit for bit") {
  const fs::path d = fresh_dir("train_dagger");
  REQUIRE(run_ranks(0,
                    "expert --scene " + kScenes + "/circle_crossing.toml --episodes 2 --seed 0 --threads 1 --out " +
                        (d / "demos.csv").string(),
                    d / "expert.log") == 0);
  std::ofstream(d / "dagger.toml") << "[network]\npolicy_hidden = [8]\nlstm_hidden = 8\ndisc_hidden = [8]\n"
                                      "[episode]\nscene_episodes = 2\n[bc]\nepochs = 2\ndagger_rounds = 2\n"
                                      "dagger_epochs = 1\n";
  for (int ranks : {0, 2})
    REQUIRE(run_ranks(ranks,
                      "train --algo crowdgail --scene " + kScenes + "/circle_crossing.toml --demos " +
                          (d / "demos.csv").string() + " --config " + (d / "dagger.toml").string() +
                          " --seed 3 --threads 1 --quiet --out " + (d / ("m" + std::to_string(ranks))).string(),
                      d / ("train" + std::to_string(ranks) + ".log")) == 0);
  for (const char* f : {"model.ckpt", "dagger/round_1/model.ckpt", "dagger/round_2/model.ckpt", "dagger_log.csv"}) {
    CAPTURE(f);
    const std::string one = slurp(d / "m0" / f);
    REQUIRE(one.size() > 50);
    CHECK(slurp(d / "m2" / f) == one);
  }
}

TEST_CASE("mpirun -np 2 and 3: train with gradient chunks (data-parallel updates) gives the one-process model") {
  const fs::path d = fresh_dir("train_chunks");
  // 128 samples per minibatch and discriminator batch: 4 chunks of 32, shared over the ranks.
  std::ofstream(d / "chunks.toml") << "[train]\nsteps_per_iter = 128\ncheckpoint_every = 1\ngrad_chunk = 32\n"
                                      "[network]\npolicy_hidden = [8]\nlstm_hidden = 8\ndisc_hidden = [8]\n"
                                      "[ppo]\nminibatch = 128\nepochs = 2\nmirror_coef = 1.0\n"
                                      "[bc]\nepochs = 2\ngail_coef = 1.0\n";
  const std::string demos = std::string(CROWDGAIL_TESTS_DIR) + "/data/learn/tiny_demos.csv";
  struct Run {
    int ranks, threads;
  };
  for (const Run run : {Run{0, 1}, Run{0, 2}, Run{2, 1}, Run{3, 1}}) {
    const std::string name = "m" + std::to_string(run.ranks) + "_" + std::to_string(run.threads);
    REQUIRE(run_ranks(run.ranks,
                      "train --algo crowdgail --scene " + kScenes + "/circle_crossing.toml --demos " + demos +
                          " --config " + (d / "chunks.toml").string() + " --steps 384 --seed 3 --threads " +
                          std::to_string(run.threads) + " --quiet --out " + (d / name).string(),
                      d / (name + ".log")) == 0);
  }
  const std::string model = slurp(d / "m0_1" / "model.ckpt");
  REQUIRE(model.size() > 100);
  for (const char* name : {"m0_2", "m2_1", "m3_1"}) {
    CAPTURE(name);
    CHECK(slurp(d / name / "model.ckpt") == model);
    CHECK(log_without_clock(d / name / "train_log.csv") == log_without_clock(d / "m0_1" / "train_log.csv"));
  }
}

TEST_CASE("mpirun -np 2: reproduce shares its stages out and writes the one-process outputs") {
  const fs::path d = fresh_dir("reproduce");
  for (int ranks : {0, 2})
    REQUIRE(run_ranks(ranks,
                      "reproduce --out " + (d / std::to_string(ranks)).string() + " --quick --budget-scale 0.001 " +
                          "--threads 1 --quiet --no-eth-ucy --scene " + kScenes + "/circle_crossing.toml",
                      d / (std::to_string(ranks) + ".log")) == 0);
  // Everything but the wall clock: timings.json, done.json's and the report's times.
  int compared = 0;
  for (const auto& e : fs::recursive_directory_iterator(d / "0")) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), d / "0");
    const std::string name = rel.filename().string();
    if (name == "timings.json" || name == "done.json" || name == "report.md" || name == "state.ckpt" ||
        name.ends_with(".lock"))
      continue;
    CAPTURE(rel.string());
    if (name == "train_log.csv")
      CHECK(log_without_clock(d / "2" / rel) == log_without_clock(e.path()));
    else
      CHECK(slurp(d / "2" / rel) == slurp(e.path()));
    ++compared;
  }
  CHECK(compared > 40);  // demos, 6 models, 12 evaluations, tables and figures
}

// `crowdgail reproduce`'s Social-GAN ETH/UCY stage (tools/reproduce/stage_sgan_eth.cpp) called
// as a library on the five shipped splits cut to their first frames, at budget scale 0.001 (one
// iteration per training): both variants of every split trained and scored, social_gan.csv/.md
// beside the published numbers, a rerun reuses every stage, a damaged output is redone alone,
// the stage computes what its listed crowdgail train / eval commands do, 1 and 2 threads give
// the same bytes, --quick and --no-eth-ucy skip it, a missing split is
// refused.
#include <doctest/doctest.h>

#include "cli_util.h"

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "learning/sgan/data.h"
#include "learning/sgan/train.h"
#include "sim/util/errors.h"
#include "temp_dir.h"
#include "tools/reproduce/stages.h"

namespace {

namespace fs = std::filesystem;
using cg::reproduce::Run;

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// Every split of the five scenes, each file cut to the annotations of its first `frames` frames
/// (`test_frames` in test/).
fs::path write_cut_dataset(const std::string& name, int frames, int test_frames) {
  const fs::path root = cg::test::fresh_dir(name);
  for (const char* scene : {"eth", "hotel", "univ", "zara1", "zara2"})
    for (const char* split : {"train", "val", "test"}) {
      const fs::path from = fs::path(CROWDGAIL_ASSETS_DIR) / "eth_ucy" / scene / split;
      fs::create_directories(root / scene / split);
      for (const auto& f : fs::directory_iterator(from)) {
        std::istringstream in(read_all(f.path()));
        std::ofstream out(root / scene / split / f.path().filename());
        std::string line, frame, last;
        int seen = 0;
        while (std::getline(in, line)) {
          frame = line.substr(0, line.find_first_of(" \t"));
          if (frame != last && ++seen > (std::string(split) == "test" ? test_frames : frames)) break;
          last = frame;
          out << line << "\n";
        }
      }
    }
  return root;
}

/// Frames kept per file: 20 make one window, 21 give each split's train/ and val/ a few (the
/// sanitizer build's CI time: 21 trainings in all); test/ keeps 26, so that eth's one file has
/// windows of two or more pedestrians.
constexpr int kFrames = 21, kTestFrames = 26;

cg::reproduce::Options options(const std::string& out, const fs::path& dataset, int threads) {
  cg::reproduce::Options o;
  o.out = cg::test::fresh_dir(out).string();
  o.budget_scale = 0.001;
  o.threads = threads;
  o.progress = false;
  o.eth_ucy = dataset.string();
  return o;
}

/// The stage and its tables, as run() calls them.
std::string run_stage(Run& run) {
  run.training_seeds = {1};
  cg::reproduce::social_gan_eth_ucy(run);
  return cg::reproduce::sgan_eth_tables(run);
}

std::map<std::string, fs::file_time_type> mtimes(const fs::path& dir) {
  std::map<std::string, fs::file_time_type> m;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) m[fs::relative(e.path(), dir).string()] = e.last_write_time();
  return m;
}

nlohmann::json read_json(const fs::path& p) { return nlohmann::json::parse(read_all(p)); }

}  // namespace

TEST_CASE("reproduce: Social-GAN on the five ETH/UCY splits, resumable, the same bytes with 1 and 2 threads") {
  const fs::path data = write_cut_dataset("sgan_eth_small", kFrames, kTestFrames);
  const cg::reproduce::Options o2 = options("sgan_eth_t2", data, 2);
  Run run(o2);
  const std::string md = run_stage(run);
  REQUIRE(run.sgan_eth.size() == 10);
  const fs::path out = o2.out;
  for (const char* scene : {"eth", "hotel", "univ", "zara1", "zara2"})
    for (const char* algo : {"sgan", "sgan-p"}) {
      CAPTURE(scene);
      CAPTURE(algo);
      const fs::path m = out / "social_gan" / scene / algo;
      const nlohmann::json done = read_json(m / "seed_1/done.json");
      cg::SganOptions so;
      const auto train = cg::sgan::folder_windows((data / scene / "train").string(), so);
      const auto test = cg::sgan::folder_windows((data / scene / "test").string(), so);
      REQUIRE(!train.empty());
      REQUIRE(!test.empty());
      // The authors' schedule int(200 windows / 64), times the budget scale, at least 1.
      CHECK(done["iterations"] == std::max(1L, std::lround(static_cast<double>(200 * train.size() / 64) * 0.001)));
      CHECK(done["algo"] == algo);
      CHECK(done.contains("best_val_ade"));
      CHECK(cg::sgan::load_generator((m / "seed_1/model.ckpt").string()).def().pooling ==
            (std::string(algo) == "sgan-p"));
      const nlohmann::json report = read_json(m / "test.json");
      CHECK(report["protocol"] == "sgan");
      CHECK(report["method"] == algo);
      CHECK(report["samples"] == 20);
      CHECK(report["windows"] == static_cast<int>(test.size()));
      CHECK(report["trajectories"] == cg::sgan::count_trajectories(test));
      CHECK(report["ade_per_ped"].get<double>() <= report["ade"].get<double>() + 1e-12);
      CHECK(report["ade"].get<double>() > 0);
    }
  // social_gan.csv: 5 scenes x 2 variants and the two averages, beside the published numbers.
  const std::string csv = read_all(out / "social_gan.csv");
  CHECK(std::count(csv.begin(), csv.end(), '\n') == 1 + 12);
  CHECK(csv.find("zara1,SGAN-20V-20,sgan,1,") != std::string::npos);
  CHECK(csv.find(",0.34000000000000002,0.68999999999999995,0.34000000000000002,0.68999999999999995\n") !=
        std::string::npos);  // zara1's published and model-zoo SGAN-20V-20 numbers
  CHECK(read_all(out / "social_gan.md") == md);
  CHECK(md.find("| eth | ") != std::string::npos);
  CHECK(md.find("(5 of 5 scenes) | 0.58 / 1.18 | 0.48 / 0.96 |") != std::string::npos);
  CHECK(md.find("not run") == std::string::npos);

  // The report's commands compute the same: crowdgail train and eval give the stage's model and scores.
  {
    const fs::path m = cg::test::fresh_dir("sgan_eth_cli");
    const std::string dataset = (data / "hotel").string();
    REQUIRE(cg::test::run_cli("train --algo sgan-p --dataset " + dataset + " --out " + m.string() +
                              " --seed 1 --iterations 1 --threads 2 --quiet") == 0);
    CHECK(read_all(m / "model.ckpt") == read_all(out / "social_gan/hotel/sgan-p/seed_1/model.ckpt"));
    REQUIRE(cg::test::run_cli("eval --protocol sgan --dataset " + dataset + " --model " + m.string() +
                              " --samples 20 --seed 0 --json " + (m / "test.json").string()) == 0);
    nlohmann::json a = read_json(m / "test.json"), b = read_json(out / "social_gan/hotel/sgan-p/test.json");
    a.erase("model"), b.erase("model");
    CHECK(a == b);
  }

  // A rerun reuses every stage; a damaged output is redone alone.
  const auto before = mtimes(out);
  {
    Run again(o2);
    CHECK(run_stage(again) == md);
    CHECK(mtimes(out) == before);
  }
  fs::remove(out / "social_gan/hotel/sgan/test.json");
  { std::ofstream(out / "social_gan/zara2/sgan-p/seed_1/done.json", std::ios::trunc) << "{\"iterations\": \"1\"}\n"; }
  {
    Run again(o2);
    CHECK(run_stage(again) == md);
    const auto after = mtimes(out);
    for (const auto& entry : before) {
      const std::string& rel = entry.first;
      CAPTURE(rel);
      const bool redone = rel.rfind("social_gan/hotel/sgan/test.json", 0) == 0 ||
                          rel.rfind("social_gan/zara2/sgan-p/", 0) == 0;  // its training, then its eval
      if (!redone && rel.find("social_gan/") == 0) CHECK(after.at(rel) == entry.second);
    }
    CHECK(read_json(out / "social_gan/zara2/sgan-p/seed_1/done.json")["iterations"].is_number_integer());
  }

  // One thread gives the same models and scores as two.
  const cg::reproduce::Options o1 = options("sgan_eth_t1", data, 1);
  Run one(o1);
  CHECK(run_stage(one) == md);
  int compared = 0;
  for (const auto& e : fs::recursive_directory_iterator(fs::path(o1.out) / "social_gan")) {
    const std::string name = e.path().filename().string();
    if (!e.is_regular_file() || name == "train_log.csv" || name == "done.json" || name == "state.ckpt") continue;
    const fs::path rel = fs::relative(e.path(), o1.out);
    CAPTURE(rel);
    if (name == "test.json") {  // it names the model folder
      nlohmann::json a = read_json(e.path()), b = read_json(out / rel);
      a.erase("model"), b.erase("model");
      CHECK(a == b);
    } else {
      CHECK(read_all(e.path()) == read_all(out / rel));
    }
    ++compared;
  }
  CHECK(compared == 20);  // model.ckpt and test.json of each training
}

TEST_CASE("reproduce: the Social-GAN ETH/UCY stage is skipped in --quick and with --no-eth-ucy; a missing split is "
          "refused") {
  const fs::path data = write_cut_dataset("sgan_eth_skip", kFrames, kTestFrames);
  cg::reproduce::Options o = options("sgan_eth_skip_out", data, 1);
  o.quick = true;
  {
    Run run(o);
    CHECK(run_stage(run).find("not run") != std::string::npos);
    CHECK(run.sgan_eth.empty());
    CHECK(!run.notes.empty());
  }
  o.quick = false;
  o.no_eth_ucy = true;
  {
    Run run(o);
    run_stage(run);
    CHECK(run.sgan_eth.empty());
  }
  CHECK_FALSE(fs::exists(fs::path(o.out) / "social_gan"));
  o.no_eth_ucy = false;
  fs::remove_all(data / "univ" / "val");
  Run run(o);
  try {
    run_stage(run);
    FAIL("a missing split must be refused");
  } catch (const cg::InputError& e) {
    CHECK(std::string(e.what()).find("univ/val") != std::string::npos);
  }
}

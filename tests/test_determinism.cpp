// Determinism (Box2D v3's test_determinism, STYLE.md practice 8): a rollout of every shipped
// scene is hashed (FNV-1a over the bytes of every recorded position and velocity double)
// and compared with the expected hash below; 1 and 2 threads must give the same hash.
//
// When a change to the simulator, a generator or an expert changes trajectories on
// purpose, the failing check prints the new hash: update the table in the same commit and
// say why in its message.
#include <doctest/doctest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "sim/episode.h"
#include "sim/scene.h"

namespace fs = std::filesystem;

namespace {

/// Episodes (seeds 0..kEpisodes-1) hashed per scene.
constexpr int kEpisodes = 3;

struct Fnv1a {
  std::uint64_t h = 0xcbf29ce484222325ull;
  void bytes(const void* p, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 0x100000001b3ull;
  }
  void f64(double v) { bytes(&v, sizeof v); }
  void i32(int v) { bytes(&v, sizeof v); }
};

std::uint64_t hash_rollout(std::span<const cg::EpisodeResult> results) {
  Fnv1a f;
  for (const auto& r : results)
    for (const auto& t : r.trajectories) {
      f.i32(t.episode);
      f.i32(t.agent);
      f.i32(static_cast<int>(t.points.size()));
      for (const auto& p : t.points) {
        f.f64(p.position.x);
        f.f64(p.position.y);
        f.f64(p.velocity.x);
        f.f64(p.velocity.y);
      }
    }
  return f.h;
}

std::string hex(std::uint64_t h) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "0x%016llxull", static_cast<unsigned long long>(h));
  return buf;
}

/// Expected hash of seeds 0..2 of each scenes/*.toml with its own controllers (audit off,
/// it does not move anything), and of circle_crossing under --policy social_force. A scene
/// of more than 1000 agents (stadium_exit) is hashed over seed 0's first second only.
const std::map<std::string, std::uint64_t> kExpected = {
    {"bottleneck.toml", 0xda3216833bc85b0full},
    {"circle_crossing.toml", 0xbf5691c44008f355ull},
    {"circle_crossing.toml+social_force", 0xcde5ae6f30d82cadull},
    {"corridor.toml", 0x63750e2a36fd91aeull},
    {"crowdnav_circle_crossing.toml", 0xd0b50ca1db196becull},  // kinematic, float ORCA, robot end (issue 10)
    {"eth_ucy_open.toml", 0x4c541c8eb87f7dd5ull},
    {"group_crossing.toml", 0x6d63ebda2a2571b7ull},
    {"square_crossing.toml", 0xac16140c222fd849ull},
    {"stadium_exit.toml", 0xcd552414139fea7bull},  // 50,000 agents, seed 0's first second
};

std::vector<fs::path> shipped_scenes() {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(CROWDGAIL_SCENES_DIR))
    if (e.path().extension() == ".toml") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace

TEST_CASE("every shipped scene rolls out to its expected hash, on 1 and 2 threads") {
  const auto files = shipped_scenes();
  REQUIRE(files.size() >= 6);
  for (const fs::path& file : files) {
    cg::Scene scene = cg::load_scene(file.string());
    int episodes = kEpisodes;
    if (cg::resolve_agents(scene, 0).size() > 1000) {  // a crowd of thousands: its first second, seed 0
      scene.time_limit = 1.0;
      episodes = 1;
    }
    for (const std::string policy : {"", "social_force"}) {
      const std::string key = file.filename().string() + (policy.empty() ? "" : "+" + policy);
      if (!policy.empty() && !kExpected.count(key)) continue;
      CAPTURE(key);
      cg::EpisodeOptions opt;
      opt.audit = false;
      opt.expert_override = policy;
      const auto one = cg::run_episodes(scene, 0, episodes, opt, 1);
      const auto two = cg::run_episodes(scene, 0, episodes, opt, 2);
      const std::uint64_t h1 = hash_rollout(one), h2 = hash_rollout(two);
      CHECK(h1 == h2);
      // Every shipped scene must have an expected hash here.
      REQUIRE_MESSAGE(kExpected.count(key),
                      "no expected hash for " << key << ": add {\"" << key << "\", " << hex(h1) << "}");
      CHECK_MESSAGE(h1 == kExpected.at(key),
                    key << " hashes to " << hex(h1) << ", expected " << hex(kExpected.at(key)));
    }
  }
}

TEST_CASE("the audit does not change the rollout, and reruns are identical") {
  const cg::Scene scene = cg::load_scene(std::string(CROWDGAIL_SCENES_DIR) + "/corridor.toml");
  cg::EpisodeOptions off;
  off.audit = false;
  const auto a = cg::run_episodes(scene, 5, 2, {}, 1);
  const auto b = cg::run_episodes(scene, 5, 2, off, 1);
  CHECK(hash_rollout(a) == hash_rollout(b));
  CHECK(hash_rollout(b) == hash_rollout(cg::run_episodes(scene, 5, 2, off, 2)));
  // The hash sees a one-ulp change in one coordinate.
  auto c = b;
  double& x = c[1].trajectories[3].points[10].position.x;
  x = std::nextafter(x, 1e9);
  CHECK(hash_rollout(c) != hash_rollout(b));
}

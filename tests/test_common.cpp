// Shared sim utilities: error positions and atomic output files.
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>

#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"
#include "sim/vec2.h"

namespace fs = std::filesystem;

TEST_CASE("InputError prefixes FILE:LINE:COLUMN") {
  cg::InputError e({"scenes/x.toml", 3, 7}, "unknown key 'radus'");
  CHECK(std::string(e.what()) == "scenes/x.toml:3:7: unknown key 'radus'");
  cg::InputError f({"a.csv", 4, 0}, "bad");
  CHECK(std::string(f.what()) == "a.csv:4: bad");
}

TEST_CASE("AtomicFile leaves nothing behind unless committed") {
  const fs::path dir = fs::temp_directory_path() / "crowdgail_test_atomic";
  fs::create_directories(dir);
  const std::string target = (dir / "out.txt").string();
  fs::remove(target);
  {
    cg::AtomicFile f(target);
    f.stream() << "partial";
  }  // destroyed without commit: no target, no temporary
  CHECK_FALSE(fs::exists(target));
  CHECK(fs::is_empty(dir));
  cg::write_file_atomic(target, "hello");
  CHECK(cg::read_file(target) == "hello");
  CHECK_THROWS_AS(cg::read_file((dir / "missing").string()), cg::InputError);
  // A file over the limit is refused before it is read: sparse, so 10 GB costs no disk.
  const std::string big = (dir / "big.csv").string();
  { std::ofstream(big, std::ios::binary); }
  fs::resize_file(big, 10'000'000'000ull);
  try {
    cg::read_file(big);
    FAIL("read a 10 GB file");
  } catch (const cg::InputError& e) {
    CHECK(std::string(e.what()) == big + ": file of 10000000000 bytes is too large; allowed: at most 1073741824 bytes");
  }
  CHECK_THROWS_WITH(cg::read_file(target, 4), (target + ": file of 5 bytes is too large; allowed: at most 4 bytes").c_str());
  CHECK(cg::read_file(target, 5) == "hello");
  fs::remove_all(dir);
}

TEST_CASE("Vec2 helpers") {
  CHECK(cg::norm(cg::Vec2{3, 4}) == doctest::Approx(5));
  CHECK(cg::clip_length({3, 4}, 1.0).x == doctest::Approx(0.6));
  CHECK(cg::clip_length({0.3, 0.4}, 1.0) == cg::Vec2{0.3, 0.4});
  CHECK(cg::det({1, 0}, {0, 1}) == 1.0);
}

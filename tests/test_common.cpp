// Shared sim utilities: error positions, atomic output files and the CSV reader.
#include <doctest/doctest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "sim/util/atomic_file.h"
#include "sim/util/csv.h"
#include "sim/util/errors.h"
#include "sim/vec2.h"
#include "temp_dir.h"

namespace fs = std::filesystem;

TEST_CASE("InputError prefixes FILE:LINE:COLUMN") {
  cg::InputError e({"scenes/x.toml", 3, 7}, "unknown key 'radus'");
  CHECK(std::string(e.what()) == "scenes/x.toml:3:7: unknown key 'radus'");
  cg::InputError f({"a.csv", 4, 0}, "bad");
  CHECK(std::string(f.what()) == "a.csv:4: bad");
}

TEST_CASE("remove_stale_temporaries removes a killed writer's temporaries, never a live one's") {
  const fs::path dir = cg::test::fresh_dir("stale");
  const pid_t dead = ::fork();  // a pid that ran and ended
  if (dead == 0) ::_exit(0);
  REQUIRE(dead > 0);
  ::waitpid(dead, nullptr, 0);
  const std::string self = std::to_string(::getpid()), gone = std::to_string(dead);
  fs::create_directories(dir / "sub");
  const std::vector<std::string> names{"a.csv.tmp." + gone, "b.csv.tmp." + self, "c.tmp.x", "d.csv",
                                       "sub/e.ckpt.tmp." + gone};
  for (const std::string& name : names) std::ofstream(dir / name) << "x";
  CHECK(cg::remove_stale_temporaries(dir.string(), false) == 1);
  CHECK_FALSE(fs::exists(dir / ("a.csv.tmp." + gone)));
  CHECK(fs::exists(dir / ("b.csv.tmp." + self)));  // this process is alive
  CHECK(fs::exists(dir / "c.tmp.x"));
  CHECK(fs::exists(dir / "d.csv"));
  CHECK(fs::exists(dir / "sub" / ("e.ckpt.tmp." + gone)));  // not recursive
  CHECK(cg::remove_stale_temporaries(dir.string(), true) == 1);
  CHECK_FALSE(fs::exists(dir / "sub" / ("e.ckpt.tmp." + gone)));
  CHECK(cg::remove_stale_temporaries((dir / "missing").string(), true) == 0);
}

TEST_CASE("AtomicFile leaves nothing behind unless committed") {
  const fs::path dir = cg::test::scratch_path("atomic");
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
  CHECK_THROWS_WITH(cg::read_file(target, 4),
                    (target + ": file of 5 bytes is too large; allowed: at most 4 bytes").c_str());
  CHECK(cg::read_file(target, 5) == "hello");
  fs::remove_all(dir);
}

TEST_CASE("Vec2 helpers") {
  CHECK(cg::norm(cg::Vec2{3, 4}) == doctest::Approx(5));
  CHECK(cg::clip_length({3, 4}, 1.0).x == doctest::Approx(0.6));
  CHECK(cg::clip_length({0.3, 0.4}, 1.0) == cg::Vec2{0.3, 0.4});
  CHECK(cg::det({1, 0}, {0, 1}) == 1.0);
}

namespace {

/// Every non-blank line of `text` as "LINE: text@column|text@column...".
std::vector<std::string> csv_lines(const std::string& text, char delimiter = ',') {
  cg::CsvReader csv(text, "t.csv", delimiter);
  std::vector<std::string> out;
  while (csv.next()) {
    std::string l = std::to_string(csv.line()) + ":";
    for (const cg::CsvField& f : csv.fields()) {
      l += ' ';
      l += f.text;
      l += '@';
      l += std::to_string(f.column);
    }
    out.push_back(l);
  }
  return out;
}

std::string csv_error(const std::string& text) {
  try {
    csv_lines(text);
  } catch (const cg::InputError& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace

TEST_CASE("CsvReader: fields with their columns; blank lines, CRLF and a byte-order mark") {
  using V = std::vector<std::string>;
  // Fields are trimmed of spaces and tabs; an empty field points where it starts.
  CHECK(csv_lines("a, b ,\tc\n") == V{"1: a@1 b@4 c@8"});
  CHECK(csv_lines("a,,  ,d") == V{"1: a@1 @3 @4 d@7"});
  // Blank lines are skipped but counted; '\r' before '\n' ends the line; a BOM is skipped.
  CHECK(csv_lines("\xEF\xBB\xBFx,y\r\n\r\n \t\n1,2\r\n") == V{"1: x@1 y@3", "4: 1@1 2@3"});
  CHECK(csv_lines("").empty());
  // Runs of spaces, tabs and CRs separate the fields of ETH/UCY files; none is empty.
  CHECK(csv_lines("  10\t 1.5  -2 \r\n\t\n3 4", cg::CsvReader::kBlankRuns) == V{"1: 10@3 1.5@7 -2@12", "3: 3@1 4@3"});
  // Quotes are not special.
  CHECK(csv_lines("\"a,b\"") == V{"1: \"a@1 b\"@4"});
}

TEST_CASE("CsvReader: end positions, and limits against hostile files") {
  cg::CsvReader csv("a,b\nccc\n\n", "t.csv");
  REQUIRE(csv.next());
  CHECK(csv.end_column() == 4);
  REQUIRE(csv.next());
  CHECK(csv.line_text() == "ccc");
  CHECK_FALSE(csv.next());
  CHECK(csv.line() == 3);      // the last line read, blank or not
  CHECK(csv.end_line() == 4);  // the text ends after a newline
  cg::CsvReader crlf("a,b\r\n", "t.csv");
  REQUIRE(crlf.next());
  CHECK(crlf.end_column() == 4);  // the '\r' belongs to the line ending
  CHECK(cg::CsvReader("a\nb", "t.csv").end_line() == 2);
  CHECK(cg::CsvReader("", "t.csv").end_line() == 1);

  std::string many = "x\n";
  many.append(2 * cg::CsvReader::kMaxFields, ',');
  CHECK(csv_error(many) == "t.csv:2:" + std::to_string(cg::CsvReader::kMaxFields + 1) + ": line has more than " +
                               std::to_string(cg::CsvReader::kMaxFields) + " fields; at most " +
                               std::to_string(cg::CsvReader::kMaxFields) + " are allowed");
  CHECK(csv_lines(std::string(cg::CsvReader::kMaxLineBytes, '7')).size() == 1);
  std::string longer(cg::CsvReader::kMaxLineBytes + 2, '7');  // one byte too many on line 2
  longer[0] = '\n';
  CHECK(csv_error(longer) == "t.csv:2:" + std::to_string(cg::CsvReader::kMaxLineBytes + 1) + ": line is " +
                                 std::to_string(cg::CsvReader::kMaxLineBytes + 1) + " bytes long; at most " +
                                 std::to_string(cg::CsvReader::kMaxLineBytes) + " are allowed");
}

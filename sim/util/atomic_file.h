#pragma once
// Output files are written to a temporary file beside the target and renamed into place
// on commit(), so a failed or interrupted run never leaves a partial file.
#include <cstdint>
#include <fstream>
#include <string>
#include <string_view>

namespace cg {

class AtomicFile {
 public:
  /// Opens "<path>.tmp.<pid>" for writing; throws std::runtime_error naming `path` on failure.
  explicit AtomicFile(std::string path, bool binary = false);
  /// Removes the temporary file unless commit() succeeded.
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::ostream& stream() { return out_; }
  /// Temporary path, for libraries that write by file name (libpng, libavformat).
  const std::string& temp_path() const { return temp_; }
  /// Flushes, closes and renames onto the target path; throws on any I/O failure.
  void commit();

 private:
  std::string path_;
  std::string temp_;
  std::ofstream out_;
  bool committed_ = false;
};

/// Writes `content` to `path` atomically.
void write_file_atomic(const std::string& path, std::string_view content);
/// Removes the temporary files ("NAME.tmp.PID") that writers killed before their commit left
/// in `dir` (and its subfolders with `recursive`): only those whose PID runs no process, so a
/// live writer's file is never touched. Returns how many were removed; a missing `dir` is 0.
int remove_stale_temporaries(const std::string& dir, bool recursive);
/// Largest input file read_file accepts by default: 1 GiB, far above any real scene, CSV or
/// dataset (the largest shipped input is under 1 MiB) and below 2^31 lines, which the text
/// readers count in an int (docs/reliability.md, "Limits").
inline constexpr std::uintmax_t kMaxInputBytes = std::uintmax_t{1} << 30;
/// Reads a whole file; throws InputError naming the file when it cannot be read or holds
/// more than `max_bytes` (checked before reading).
std::string read_file(const std::string& path, std::uintmax_t max_bytes = kMaxInputBytes);

}  // namespace cg

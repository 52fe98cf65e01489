#pragma once
// Versioned binary checkpoints: a header of key/value strings naming the architecture (layer
// sizes, algorithm, observation spec, ...) and named arrays (the flat parameter vector,
// optimiser and normaliser state), protected by an FNV-1a 64 checksum.
//
// File layout (all integers little-endian):
//   "CGNNCKPT" (8 bytes) | u32 version (= 1)
//   u32 n_entries, then per entry: u32 key length, key bytes, u32 value length, value bytes
//   u32 n_arrays,  then per array: u32 name length, name bytes, u64 count, count IEEE-754
//                                  binary64 values (float32 parameters widen losslessly)
//   u64 FNV-1a 64 of every preceding byte, with the offset basis 1469598103934665603 (one digit
//       short of the standard 14695981039346656037: written so since version 1; kept, so that
//       every existing file still loads; an independent reader must use this constant)
// load_checkpoint() validates every length against the bytes left, the magic, the version
// and the checksum, and throws cg::InputError naming the file and what is wrong.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "learning/nn/core.h"

namespace cg::nn {

struct Checkpoint {
  static constexpr std::uint32_t kVersion = 1;
  std::vector<std::pair<std::string, std::string>> header;          ///< in insertion order
  std::vector<std::pair<std::string, std::vector<double>>> arrays;  ///< in insertion order

  /// Sets (or replaces) a header entry.
  void set(const std::string& key, const std::string& value);
  /// Header value, or nullptr when absent.
  const std::string* find(const std::string& key) const;
  /// Stores a vector under `name` (replacing an array of that name).
  template <class S>
  void put(const std::string& name, const Vec<S>& values);
  void put(const std::string& name, std::vector<double> values);
  /// The array `name`; nullptr when absent.
  const std::vector<double>* array(const std::string& name) const;
};

/// Writes atomically (cg::AtomicFile); throws std::runtime_error on I/O failure.
void save_checkpoint(const std::string& path, const Checkpoint& ckpt);
/// Reads and validates; throws cg::InputError on a missing, truncated, corrupt or
/// unsupported file.
Checkpoint load_checkpoint(const std::string& path);

/// Throws cg::InputError (naming `path`) unless every expected key is in the header with
/// the same value: "architecture mismatch: 'hidden' is '64,64' in the file, expected '100,100'".
void require_header(const Checkpoint& ckpt, const std::vector<std::pair<std::string, std::string>>& expected,
                    const std::string& path);
/// Copies array `name` into `out`; throws cg::InputError (naming `path`) when it is absent
/// or does not hold exactly `size` values.
template <class S>
void read_array(const Checkpoint& ckpt, const std::string& name, Index size, Vec<S>& out, const std::string& path);

}  // namespace cg::nn

// Checkpoint files of learning/nn/checkpoint.h.
#include "learning/nn/checkpoint.h"

#include <cmath>
#include <cstring>

#include "sim/util/atomic_file.h"
#include "sim/util/errors.h"

namespace cg::nn {

namespace {

constexpr char kMagic[8] = {'C', 'G', 'N', 'N', 'C', 'K', 'P', 'T'};
constexpr std::uint32_t kMaxString = 1u << 20;  // 1 MiB per key, value or name

std::uint64_t fnv1a64(const char* data, std::size_t n) {
  std::uint64_t h = 1469598103934665603ull;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(data[i]);
    h *= 1099511628211ull;
  }
  return h;
}

void put_u32(std::string& out, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) out.push_back(static_cast<char>((v >> (8 * k)) & 0xffu));
}
void put_u64(std::string& out, std::uint64_t v) {
  for (int k = 0; k < 8; ++k) out.push_back(static_cast<char>((v >> (8 * k)) & 0xffu));
}
void put_str(std::string& out, const std::string& s) {
  put_u32(out, static_cast<std::uint32_t>(s.size()));
  out += s;
}

// Bounds-checked little-endian reader over the file's bytes.
class Reader {
 public:
  Reader(const std::string& path, const std::string& bytes, std::size_t end) : path_(path), bytes_(bytes), end_(end) {}
  std::size_t pos() const { return pos_; }
  [[noreturn]] void fail(const std::string& what) const {
    throw InputError({path_, 0, 0}, "corrupt checkpoint at byte " + std::to_string(pos_) + ": " + what +
                                        "; re-save the checkpoint or use another file");
  }
  void need(std::uint64_t n, const char* what) const {
    if (n > end_ - pos_) fail(std::string("truncated ") + what);
  }
  std::uint32_t u32(const char* what) {
    need(4, what);
    std::uint32_t v = 0;
    for (int k = 0; k < 4; ++k)
      v |= static_cast<std::uint32_t>(static_cast<unsigned char>(bytes_[pos_ + k])) << (8 * k);
    pos_ += 4;
    return v;
  }
  std::uint64_t u64(const char* what) {
    need(8, what);
    std::uint64_t v = 0;
    for (int k = 0; k < 8; ++k)
      v |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes_[pos_ + k])) << (8 * k);
    pos_ += 8;
    return v;
  }
  std::string str(const char* what) {
    const std::uint32_t n = u32(what);
    if (n > kMaxString) fail(std::string(what) + " longer than 1 MiB");
    need(n, what);
    std::string s = bytes_.substr(pos_, n);
    pos_ += n;
    return s;
  }

 private:
  const std::string& path_;
  const std::string& bytes_;
  std::size_t end_;
  std::size_t pos_ = 0;
};

}  // namespace

void Checkpoint::set(const std::string& key, const std::string& value) {
  for (auto& [k, v] : header)
    if (k == key) {
      v = value;
      return;
    }
  header.emplace_back(key, value);
}

const std::string* Checkpoint::find(const std::string& key) const {
  for (const auto& [k, v] : header)
    if (k == key) return &v;
  return nullptr;
}

void Checkpoint::put(const std::string& name, std::vector<double> values) {
  for (auto& [n, a] : arrays)
    if (n == name) {
      a = std::move(values);
      return;
    }
  arrays.emplace_back(name, std::move(values));
}

template <class S>
void Checkpoint::put(const std::string& name, const Vec<S>& values) {
  put(name, std::vector<double>(values.data(), values.data() + values.size()));
}

const std::vector<double>* Checkpoint::array(const std::string& name) const {
  for (const auto& [n, a] : arrays)
    if (n == name) return &a;
  return nullptr;
}

void save_checkpoint(const std::string& path, const Checkpoint& ckpt) {
  std::string out(kMagic, sizeof kMagic);
  put_u32(out, Checkpoint::kVersion);
  put_u32(out, static_cast<std::uint32_t>(ckpt.header.size()));
  for (const auto& [k, v] : ckpt.header) {
    put_str(out, k);
    put_str(out, v);
  }
  put_u32(out, static_cast<std::uint32_t>(ckpt.arrays.size()));
  for (const auto& [name, values] : ckpt.arrays) {
    put_str(out, name);
    put_u64(out, values.size());
    for (double x : values) {
      std::uint64_t bits;
      std::memcpy(&bits, &x, sizeof bits);
      put_u64(out, bits);
    }
  }
  put_u64(out, fnv1a64(out.data(), out.size()));
  AtomicFile file(path, /*binary=*/true);
  file.stream().write(out.data(), static_cast<std::streamsize>(out.size()));
  file.commit();
}

Checkpoint load_checkpoint(const std::string& path) {
  // The largest network the config allows (8 layers of 4096) with its optimiser state is
  // about 4 GiB; a larger file is not a checkpoint of this program.
  const std::string bytes = read_file(path, std::uintmax_t{16} << 30);
  const SourcePos where{path, 0, 0};
  if (bytes.size() < sizeof kMagic || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    throw InputError(where, "not a crowdgail checkpoint (bad magic); expected a file written by crowdgail train");
  if (bytes.size() < sizeof kMagic + 4 + 8)
    throw InputError(where, "truncated checkpoint (" + std::to_string(bytes.size()) + " bytes); re-save it");
  const std::size_t body = bytes.size() - 8;
  // Version first (so a newer format is reported as such), then the checksum.
  std::uint32_t version = 0;
  for (int k = 0; k < 4; ++k)
    version |= static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[sizeof kMagic + k])) << (8 * k);
  if (version != Checkpoint::kVersion)
    throw InputError(where, "checkpoint version " + std::to_string(version) +
                                " is not supported; this build reads version " + std::to_string(Checkpoint::kVersion));
  std::uint64_t stored = 0;
  for (int k = 0; k < 8; ++k)
    stored |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes[body + k])) << (8 * k);
  if (stored != fnv1a64(bytes.data(), body))
    throw InputError(where, "checkpoint checksum mismatch (file truncated or corrupt); re-save it or use another file");
  Reader in(path, bytes, body);
  in.need(sizeof kMagic, "magic");
  in.u64("magic");  // skip the 8 magic bytes
  in.u32("version");
  Checkpoint ckpt;
  const std::uint32_t entries = in.u32("header count");
  for (std::uint32_t i = 0; i < entries; ++i) {
    std::string k = in.str("header key");
    std::string v = in.str("header value");
    ckpt.header.emplace_back(std::move(k), std::move(v));
  }
  const std::uint32_t arrays = in.u32("array count");
  for (std::uint32_t i = 0; i < arrays; ++i) {
    std::string name = in.str("array name");
    const std::uint64_t count = in.u64("array length");
    if (count > (body - in.pos()) / 8) in.fail("array '" + name + "' longer than the file");
    std::vector<double> values(count);
    for (std::uint64_t j = 0; j < count; ++j) {
      const std::uint64_t bits = in.u64("array values");
      std::memcpy(&values[j], &bits, sizeof bits);
    }
    ckpt.arrays.emplace_back(std::move(name), std::move(values));
  }
  if (in.pos() != body) in.fail("unexpected bytes after the last array");
  return ckpt;
}

void require_header(const Checkpoint& ckpt, const std::vector<std::pair<std::string, std::string>>& expected,
                    const std::string& path) {
  for (const auto& [key, value] : expected) {
    const std::string* found = ckpt.find(key);
    if (!found)
      throw InputError({path, 0, 0},
                       "architecture mismatch: the checkpoint has no '" + key + "'; expected '" + value + "'");
    if (*found != value)
      throw InputError({path, 0, 0}, "architecture mismatch: '" + key + "' is '" + *found +
                                         "' in the file, expected '" + value + "'");
  }
}

template <class S>
void read_array(const Checkpoint& ckpt, const std::string& name, Index size, Vec<S>& out, const std::string& path) {
  const std::vector<double>* a = ckpt.array(name);
  if (!a) throw InputError({path, 0, 0}, "checkpoint has no array '" + name + "'; it was written for another model");
  if (static_cast<Index>(a->size()) != size)
    throw InputError({path, 0, 0}, "array '" + name + "' holds " + std::to_string(a->size()) + " values, expected " +
                                       std::to_string(size));
  for (Index i = 0; i < size; ++i)
    if (!std::isfinite((*a)[static_cast<std::size_t>(i)]))
      throw InputError({path, 0, 0}, "array '" + name + "' value " + std::to_string(i) +
                                         " is not finite; only finite numbers are allowed");
  // Copy into `out`'s own storage: models' layers hold views into their parameter vector,
  // so the vector must never be reallocated (a move would leave those views dangling).
  if (out.size() != size) out.resize(size);
  for (Index i = 0; i < size; ++i) out(i) = static_cast<S>((*a)[static_cast<std::size_t>(i)]);
}

template void Checkpoint::put<float>(const std::string&, const Vec<float>&);
template void Checkpoint::put<double>(const std::string&, const Vec<double>&);
template void read_array<float>(const Checkpoint&, const std::string&, Index, Vec<float>&, const std::string&);
template void read_array<double>(const Checkpoint&, const std::string&, Index, Vec<double>&, const std::string&);

}  // namespace cg::nn

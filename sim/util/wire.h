#pragma once
// Results as bytes, for handing them between MPI ranks (sim/util/ranks.h): a writer and a
// reader of trivially copyable values, vectors of them and strings, in the machine's own
// representation (every rank of a job runs the same build on the same architecture), and
// gather_in_order, which runs this rank's share of n items and returns all n on every rank.
#include <cstddef>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "sim/util/ranks.h"

namespace cg {

template <class T>
concept Plain = std::is_trivially_copyable_v<T>;

class ByteWriter {
 public:
  template <Plain T>
  void put(const T& v) {
    bytes_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  template <Plain T>
  void put(const std::vector<T>& v) {
    put(v.size());
    bytes_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void put(const std::string& s) {
    put(s.size());
    bytes_.append(s);
  }
  std::string take() { return std::move(bytes_); }

 private:
  std::string bytes_;
};

class ByteReader {
 public:
  explicit ByteReader(const std::string& bytes) : bytes_(bytes) {}
  template <Plain T>
  void get(T& v) {
    std::memcpy(&v, take(sizeof(T)), sizeof(T));
  }
  template <Plain T>
  void get(std::vector<T>& v) {
    std::size_t n = 0;
    get(n);
    if (n > (bytes_.size() - at_) / (sizeof(T) > 0 ? sizeof(T) : 1)) throw std::runtime_error("ByteReader: truncated");
    v.resize(n);
    if (n > 0) std::memcpy(v.data(), take(n * sizeof(T)), n * sizeof(T));
  }
  void get(std::string& s) {
    std::size_t n = 0;
    get(n);
    const char* p = take(n);
    s.assign(p, n);
  }
  bool done() const { return at_ == bytes_.size(); }

 private:
  const char* take(std::size_t n) {
    if (n > bytes_.size() - at_) throw std::runtime_error("ByteReader: truncated");
    const char* p = bytes_.data() + at_;
    at_ += n;
    return p;
  }
  const std::string& bytes_;
  std::size_t at_ = 0;
};

/// Runs make(begin, end) -> std::vector<T> (end - begin items) on this rank's share of
/// [0, n) (ranks::share) and returns all n items, in order, on every rank of the current
/// group. encode(ByteWriter&, const T&) and decode(ByteReader&, T&) carry one item. With one
/// rank this is make(0, n).
template <class T, class Make, class Encode, class Decode>
std::vector<T> gather_in_order(std::size_t n, Make make, Encode encode, Decode decode) {
  if (ranks::size() == 1) return make(std::size_t{0}, n);
  const ranks::Range mine = ranks::share(n);
  std::string bytes;
  {
    const std::vector<T> part = make(mine.begin, mine.end);
    ByteWriter w;
    for (const T& item : part) encode(w, item);
    bytes = w.take();
  }
  const std::vector<std::string> parts = ranks::all_gather(bytes);
  std::vector<T> all(n);
  for (int r = 0; r < static_cast<int>(parts.size()); ++r) {
    const ranks::Range theirs = ranks::share(n, r);
    ByteReader in(parts[static_cast<std::size_t>(r)]);
    for (std::size_t k = theirs.begin; k < theirs.end; ++k) decode(in, all[k]);
    if (!in.done()) throw std::runtime_error("gather_in_order: rank " + std::to_string(r) + " sent extra bytes");
  }
  return all;
}

}  // namespace cg

#pragma once
// Results as bytes, for handing them between MPI ranks (sim/util/ranks.h), in the machine's
// own representation (every rank of a job runs the same build on the same architecture).
// A type says once which fields travel, for both directions:
//     template <class Archive> void fields(Archive& a, AgentTrajectory& t) { a(t.episode, t.agent, t.points); }
// (found by argument-dependent lookup); trivially copyable values, strings and vectors of
// anything that travels need nothing. gather_in_order runs this rank's share of n items and
// returns all n, in order, on every rank.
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

template <class T>
struct IsVector : std::false_type {};
template <class T>
struct IsVector<std::vector<T>> : std::true_type {};

class ByteWriter {
 public:
  template <class... T>
  void operator()(const T&... v) {
    (item(v), ...);
  }
  std::string take() { return std::move(bytes_); }

 private:
  template <class T>
  void item(const T& v) {
    if constexpr (Plain<T>) {
      bytes_.append(reinterpret_cast<const char*>(&v), sizeof(T));
    } else if constexpr (std::is_same_v<T, std::string>) {
      item(v.size());
      bytes_.append(v);
    } else if constexpr (IsVector<T>::value) {
      item(v.size());
      if constexpr (Plain<typename T::value_type>)
        bytes_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(typename T::value_type));
      else
        for (const auto& e : v) item(e);
    } else {
      fields(*this, const_cast<T&>(v));  // the writer only reads the fields
    }
  }
  std::string bytes_;
};

class ByteReader {
 public:
  explicit ByteReader(const std::string& bytes) : bytes_(bytes) {}
  ByteReader(std::string&&) = delete;  // it keeps a reference: the bytes must outlive the reader
  template <class... T>
  void operator()(T&... v) {
    (item(v), ...);
  }
  bool done() const { return at_ == bytes_.size(); }

 private:
  template <class T>
  void item(T& v) {
    if constexpr (Plain<T>) {
      std::memcpy(&v, take(sizeof(T)), sizeof(T));
    } else if constexpr (std::is_same_v<T, std::string>) {
      const std::size_t n = count(1);
      v.assign(take(n), n);
    } else if constexpr (IsVector<T>::value) {
      using E = typename T::value_type;
      v.resize(count(Plain<E> ? sizeof(E) : 1));
      if constexpr (Plain<E>) {
        if (!v.empty()) std::memcpy(v.data(), take(v.size() * sizeof(E)), v.size() * sizeof(E));
      } else {
        for (auto& e : v) item(e);
      }
    } else {
      fields(*this, v);
    }
  }
  /// A length, checked against the bytes left for items of at least `bytes_each`.
  std::size_t count(std::size_t bytes_each) {
    std::size_t n = 0;
    item(n);
    if (n > (bytes_.size() - at_) / bytes_each) throw std::runtime_error("ByteReader: truncated");
    return n;
  }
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
/// group, or (Deliver::Root) on rank 0 only, the others getting none (collective). With one
/// rank this is make(0, n).
template <class T, class Make>
std::vector<T> gather_in_order(std::size_t n, Make make, ranks::Deliver to = ranks::Deliver::Everyone) {
  if (ranks::size() == 1) return make(std::size_t{0}, n);
  const ranks::Range mine = ranks::share(n);
  std::string bytes;
  {
    ByteWriter w;
    w(make(mine.begin, mine.end));
    bytes = w.take();
  }
  const std::vector<std::string> parts = ranks::gather(bytes, to);
  std::vector<T> all;
  if (parts.empty()) return all;  // Deliver::Root, on a rank other than 0
  all.reserve(n);
  for (int r = 0; r < static_cast<int>(parts.size()); ++r) {
    ByteReader in(parts[static_cast<std::size_t>(r)]);
    std::vector<T> theirs;
    in(theirs);
    const ranks::Range expected = ranks::share(n, r);
    if (!in.done() || theirs.size() != expected.end - expected.begin)
      throw std::runtime_error("gather_in_order: rank " + std::to_string(r) + " sent a malformed share");
    for (T& item : theirs) all.push_back(std::move(item));
  }
  return all;
}

}  // namespace cg

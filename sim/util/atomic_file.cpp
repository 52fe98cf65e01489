#include "sim/util/atomic_file.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "sim/util/errors.h"

namespace cg {

AtomicFile::AtomicFile(std::string path, bool binary) : path_(std::move(path)) {
  temp_ = path_ + ".tmp." + std::to_string(::getpid());
  out_.open(temp_, binary ? std::ios::out | std::ios::binary | std::ios::trunc : std::ios::out | std::ios::trunc);
  if (!out_) {
    throw std::runtime_error(path_ + ": cannot open for writing: " + std::strerror(errno));
  }
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    out_.close();
    std::error_code ec;
    std::filesystem::remove(temp_, ec);
  }
}

void AtomicFile::commit() {
  out_.flush();
  const bool ok = static_cast<bool>(out_);
  out_.close();
  if (!ok || out_.fail()) {
    throw std::runtime_error(path_ + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(temp_, path_, ec);
  if (ec) throw std::runtime_error(path_ + ": cannot rename temporary file: " + ec.message());
  committed_ = true;
}

void write_file_atomic(const std::string& path, std::string_view content) {
  AtomicFile f(path, true);
  f.stream().write(content.data(), static_cast<std::streamsize>(content.size()));
  f.commit();
}

std::string read_file(const std::string& path, std::uintmax_t max_bytes) {
  const auto too_big = [&](const std::string& size) {
    return InputError({path, 0, 0}, "file of " + size + " bytes is too large; allowed: at most " +
                                        std::to_string(max_bytes) + " bytes");
  };
  std::error_code ec;
  if (std::filesystem::is_regular_file(path, ec)) {
    const std::uintmax_t size = std::filesystem::file_size(path, ec);
    if (!ec && size > max_bytes) throw too_big(std::to_string(size));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError({path, 0, 0}, std::string("cannot open file: ") + std::strerror(errno));
  // Read in blocks, so a pipe or a file that grows is stopped at the limit too.
  std::string out;
  char block[1 << 16];
  while (in.read(block, sizeof block) || in.gcount() > 0) {
    if (out.size() + static_cast<std::uintmax_t>(in.gcount()) > max_bytes)
      throw too_big("more than " + std::to_string(max_bytes));
    out.append(block, static_cast<std::size_t>(in.gcount()));
  }
  if (in.bad()) throw InputError({path, 0, 0}, "read error");
  return out;
}

}  // namespace cg

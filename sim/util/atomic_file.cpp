#include "sim/util/atomic_file.h"

#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <vector>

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
  const int err = errno;  // the failed write's reason, when it was one of the storage errors below
  out_.close();
  if (!ok || out_.fail()) {
    const bool storage = err == ENOSPC || err == EFBIG || err == EDQUOT || err == EIO || err == EROFS;
    throw std::runtime_error(path_ + ": write failed" + (storage ? std::string(": ") + std::strerror(err) : "") +
                             "; the previous " + path_ + ", if any, is unchanged");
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

namespace {

/// The PID of a temporary file name "NAME.tmp.PID", or 0 when `name` is not one.
pid_t temporary_owner(const std::string& name) {
  const std::size_t at = name.rfind(".tmp.");
  if (at == std::string::npos || at == 0 || at + 5 == name.size() || name.size() - (at + 5) > 9) return 0;
  pid_t pid = 0;
  for (std::size_t i = at + 5; i < name.size(); ++i) {
    if (name[i] < '0' || name[i] > '9') return 0;
    pid = pid * 10 + (name[i] - '0');
  }
  return pid;
}

}  // namespace

int remove_stale_temporaries(const std::string& dir, bool recursive) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return 0;
  std::vector<fs::path> stale;
  const auto consider = [&](const fs::directory_entry& e) {
    std::error_code e2;
    if (!e.is_regular_file(e2)) return;
    const pid_t pid = temporary_owner(e.path().filename().string());
    // kill(pid, 0) fails with ESRCH only when no process has that pid (EPERM: one does).
    if (pid > 0 && ::kill(pid, 0) != 0 && errno == ESRCH) stale.push_back(e.path());
  };
  if (recursive) {
    for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) consider(*it);
  } else {
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) consider(*it);
  }
  int removed = 0;
  for (const fs::path& p : stale) removed += fs::remove(p, ec) ? 1 : 0;
  return removed;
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

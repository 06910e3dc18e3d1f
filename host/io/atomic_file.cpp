#include "host/io/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <utility>

#include "host/core/error.h"

namespace prt {
namespace {

// Attempts at a fresh temporary name before giving up: a name is only taken when another
// AtomicFile of this process with the same counter value exists, which never happens in practice;
// 100 only bounds the loop.
constexpr int kTempNameAttempts = 100;

// Largest single write(2) request. Linux transfers at most 0x7ffff000 bytes per call anyway;
// asking for 1 GiB keeps every request below that and below SSIZE_MAX on any platform.
constexpr std::size_t kMaxWriteChunk = std::size_t{1} << 30;

std::string errno_text(int err) { return std::strerror(err); }

std::string directory_of(const std::string& path) {
  const std::filesystem::path target(path);
  return target.has_parent_path() ? target.parent_path().string() : std::string(".");
}

}  // namespace

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
  namespace fs = std::filesystem;
  static std::atomic<unsigned long> counter{0};
  const fs::path target(path_);
  if (target.filename().empty()) throw InputError(path_, "not a file name (ends in a separator)");
  const fs::path dir(directory_of(path_));
  for (int attempt = 0; attempt < kTempNameAttempts && fd_ < 0; ++attempt) {
    // Built with append, not operator+ on a temporary: GCC 12 at -O3 reports a false
    // -Wrestrict on `"." + std::string` (GCC bug 105329).
    std::string name = ".";
    name.append(target.filename().string())
        .append(".tmp.")
        .append(std::to_string(::getpid()))
        .append(".")
        .append(std::to_string(counter++));
    temp_ = (dir / name).string();
    fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd_ < 0 && errno != EEXIST) {
      const int err = errno;
      temp_.clear();
      throw InputError(path_, "cannot create file: " + errno_text(err));
    }
  }
  if (fd_ < 0) {
    temp_.clear();
    throw InputError(path_, "cannot create a temporary file next to it (every name was taken)");
  }
}

AtomicFile::~AtomicFile() {
  if (committed_) return;
  if (fd_ >= 0) ::close(fd_);
  if (!temp_.empty()) ::unlink(temp_.c_str());
}

void AtomicFile::fail(const std::string& what, int err) {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (!temp_.empty()) ::unlink(temp_.c_str());
  temp_.clear();
  throw InputError(path_, what + ": " + errno_text(err));
}

void AtomicFile::write(const void* data, std::size_t size) {
  PRT_CHECK(!committed_);
  if (fd_ < 0) throw InputError(path_, "write after a failed write");
  const char* bytes = static_cast<const char*>(data);
  for (std::size_t done = 0; done < size;) {
    const std::size_t chunk = std::min(size - done, kMaxWriteChunk);
    const ssize_t n = ::write(fd_, bytes + done, chunk);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail("cannot write", errno);
    }
    if (n == 0) fail("cannot write", ENOSPC);  // write(2) made no progress
    done += static_cast<std::size_t>(n);
  }
}

void AtomicFile::commit() {
  PRT_CHECK(!committed_);
  if (fd_ < 0) throw InputError(path_, "commit after a failed write");
  if (::fsync(fd_) != 0) fail("cannot flush to disk", errno);
  const int closed = ::close(fd_);
  fd_ = -1;
  if (closed != 0) fail("cannot close", errno);
  if (::rename(temp_.c_str(), path_.c_str()) != 0) fail("cannot rename the temporary file", errno);
  committed_ = true;
  // Make the rename durable. Best effort: the file is complete and in place whatever happens.
  const int dir = ::open(directory_of(path_).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {
    ::fsync(dir);
    ::close(dir);
  }
}

void write_file_atomically(const std::string& path, const void* data, std::size_t size) {
  AtomicFile file(path);
  file.write(data, size);
  file.commit();
}

ReadOnlyFd::ReadOnlyFd(const std::string& path)
    : path_(path), fd_(::open(path.c_str(), O_RDONLY | O_CLOEXEC)) {
  if (fd_ < 0) throw InputError(path, std::string("cannot open: ") + std::strerror(errno));
}

std::size_t ReadOnlyFd::read_at(void* out, std::size_t size, std::uint64_t offset) const {
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::pread(fd_, static_cast<char*>(out) + done, size - done,
                              static_cast<off_t>(offset + done));
    if (n < 0) {
      if (errno == EINTR) continue;
      throw InputError(path_, std::string("cannot read: ") + std::strerror(errno));
    }
    if (n == 0) break;
    done += static_cast<std::size_t>(n);
  }
  return done;
}

ReadOnlyFd::~ReadOnlyFd() { ::close(fd_); }

}  // namespace prt

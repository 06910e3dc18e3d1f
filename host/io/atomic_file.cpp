#include "host/io/atomic_file.h"

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <climits>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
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

// What a non-regular file is, for messages.
const char* kind_of(mode_t mode) {
  if (S_ISDIR(mode)) return "directory";
  if (S_ISFIFO(mode)) return "FIFO";
  if (S_ISCHR(mode)) return "character device";
  if (S_ISBLK(mode)) return "block device";
  if (S_ISSOCK(mode)) return "socket";
  if (S_ISLNK(mode)) return "symbolic link";
  return "special file";
}

// Symbolic links followed at most this many times (as the kernel's own limit, MAXSYMLINKS).
constexpr int kMaxLinks = 40;

// The file a target names: a symbolic link resolved (relative links against their directory),
// then checked: absent or regular is fine, anything else is refused.
std::string resolve_target(const std::string& path) {
  std::string target = path;
  for (int depth = 0;; ++depth) {
    struct stat st {};
    if (::lstat(target.c_str(), &st) != 0) {
      if (errno == ENOENT || errno == ENOTDIR) return target;  // the create says why
      throw InputError(path, std::string("cannot inspect the output: ") + std::strerror(errno));
    }
    if (S_ISREG(st.st_mode)) return target;
    if (!S_ISLNK(st.st_mode))
      throw InputError(path, std::string("is a ") + kind_of(st.st_mode) +
                                 ", not a regular file: refusing to replace it");
    if (depth == kMaxLinks) throw InputError(path, "too many levels of symbolic links");
    std::error_code ec;
    const std::filesystem::path link = std::filesystem::read_symlink(target, ec);
    if (ec) throw InputError(path, "cannot read the symbolic link: " + ec.message());
    target = link.is_absolute() ? link.string()
                                : (std::filesystem::path(directory_of(target)) / link).string();
  }
}

// The temporaries of this process that a signal must remove: fixed slots of fixed-size names,
// written under a mutex by AtomicFile and read by the handler (async-signal-safe: only unlink).
constexpr int kSignalSlots = 64;
constexpr std::size_t kSlotBytes = PATH_MAX;
char g_slots[kSignalSlots][kSlotBytes];
volatile sig_atomic_t g_slot_used[kSignalSlots];
std::mutex g_slots_mutex;

void remove_temporaries_and_reraise(int sig) {
  for (int i = 0; i < kSignalSlots; ++i)
    if (g_slot_used[i]) ::unlink(g_slots[i]);
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

void install_signal_handlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
      struct sigaction old {};
      if (::sigaction(sig, nullptr, &old) != 0 || old.sa_handler == SIG_IGN) continue;
      if (old.sa_handler != SIG_DFL) continue;  // someone else handles it
      struct sigaction sa {};
      sa.sa_handler = remove_temporaries_and_reraise;
      sigemptyset(&sa.sa_mask);
      ::sigaction(sig, &sa, nullptr);
    }
  });
}

// A slot for `temp` (-1 when every slot is taken or the name does not fit: that temporary is
// then removed by its destructor only).
int register_temporary(const std::string& temp) {
  install_signal_handlers();
  if (temp.size() >= kSlotBytes) return -1;
  std::lock_guard<std::mutex> lock(g_slots_mutex);
  for (int i = 0; i < kSignalSlots; ++i)
    if (!g_slot_used[i]) {
      std::memcpy(g_slots[i], temp.c_str(), temp.size() + 1);
      g_slot_used[i] = 1;
      return i;
    }
  return -1;
}

void release_temporary(int slot) {
  if (slot < 0) return;
  std::lock_guard<std::mutex> lock(g_slots_mutex);
  g_slot_used[slot] = 0;
}

// Removes the temporaries of `target_name` in `dir` left by processes that no longer exist.
void remove_stale_temporaries(const std::string& dir, const std::string& target_name) {
  const std::string prefix = temporary_name(target_name, 0, 0);
  const std::string stem = prefix.substr(0, prefix.size() - 3);  // up to ".tmp." inclusive
  DIR* d = ::opendir(dir.c_str());
  if (!d) return;
  while (const dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name.compare(0, stem.size(), stem) != 0) continue;
    const std::string rest = name.substr(stem.size());  // "<pid>.<counter>"
    const std::size_t dot = rest.find('.');
    if (dot == std::string::npos || dot == 0) continue;
    char* end = nullptr;
    const long pid = std::strtol(rest.c_str(), &end, 10);
    if (end != rest.c_str() + dot || !process_gone(pid)) continue;
    ::unlinkat(::dirfd(d), name.c_str(), 0);
  }
  ::closedir(d);
}

// FNV-1a, 64 bits, for shortened temporary names.
std::uint64_t name_hash(const std::string& s) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ull;
  return h;
}

// Longest file name (NAME_MAX on Linux), the bytes kept of a long target name, and the longest
// ".tmp.<pid>.<counter>" (two 20-digit numbers).
constexpr std::size_t kMaxNameBytes = 255, kKeptNameBytes = 64, kMaxSuffixBytes = 5 + 20 + 1 + 20;

}  // namespace

std::string temporary_name(const std::string& target_name, long pid, unsigned long counter) {
  const std::string suffix = ".tmp." + std::to_string(pid) + "." + std::to_string(counter);
  std::string name = ".";
  // Decided with the longest suffix, so that every temporary of one target is named alike.
  if (1 + target_name.size() + kMaxSuffixBytes <= kMaxNameBytes) {
    name.append(target_name);
  } else {
    char hash[17];
    std::snprintf(hash, sizeof hash, "%016llx",
                  static_cast<unsigned long long>(name_hash(target_name)));
    name.append(target_name.substr(0, kKeptNameBytes)).append("~").append(hash);
  }
  return name.append(suffix);
}

bool process_gone(long pid) {
  if (pid <= 0 || pid == static_cast<long>(::getpid())) return false;
  return ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH;
}

void require_regular_input(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return;  // the opener says what is wrong
  if (!S_ISREG(st.st_mode))
    throw InputError(path, std::string("is a ") + kind_of(st.st_mode) + ", not a regular file");
}

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
  namespace fs = std::filesystem;
  static std::atomic<unsigned long> counter{0};
  if (fs::path(path_).filename().empty())
    throw InputError(path_, "not a file name (ends in a separator)");
  target_ = resolve_target(path_);
  const fs::path target(target_);
  const fs::path dir(directory_of(target_));
  remove_stale_temporaries(dir.string(), target.filename().string());
  for (int attempt = 0; attempt < kTempNameAttempts && fd_ < 0; ++attempt) {
    temp_ =
        (dir / temporary_name(target.filename().string(), static_cast<long>(::getpid()), counter++))
            .string();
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
  slot_ = register_temporary(temp_);
}

AtomicFile::~AtomicFile() {
  release_temporary(slot_);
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

void AtomicFile::write_at(const void* data, std::size_t size, std::uint64_t offset) {
  PRT_CHECK(!committed_);
  if (fd_ < 0) throw InputError(path_, "write after a failed write");
  const char* bytes = static_cast<const char*>(data);
  for (std::size_t done = 0; done < size;) {
    const std::size_t chunk = std::min(size - done, kMaxWriteChunk);
    const ssize_t n = ::pwrite(fd_, bytes + done, chunk, static_cast<off_t>(offset + done));
    if (n < 0) {
      if (errno == EINTR) continue;
      fail("cannot write", errno);
    }
    if (n == 0) fail("cannot write", ENOSPC);  // pwrite(2) made no progress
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
  if (::rename(temp_.c_str(), target_.c_str()) != 0)
    fail("cannot rename the temporary file", errno);
  committed_ = true;
  release_temporary(slot_);
  slot_ = -1;
  // Make the rename durable. Best effort: the file is complete and in place whatever happens.
  const int dir = ::open(directory_of(target_).c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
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
    : path_(path), fd_(::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC)) {
  if (fd_ < 0) throw InputError(path, std::string("cannot open: ") + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
    const mode_t mode = st.st_mode;
    ::close(fd_);
    throw InputError(path, std::string("is a ") + kind_of(mode) + ", not a regular file");
  }
  // Regular files ignore O_NONBLOCK, but clear it so the descriptor is an ordinary one.
  ::fcntl(fd_, F_SETFL, ::fcntl(fd_, F_GETFL) & ~O_NONBLOCK);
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

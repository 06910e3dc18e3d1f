// Atomic file replacement: a reader of the target path sees either the old file or the complete
// new one, never a partial write, and a failed write leaves nothing behind.
//
// Method (POSIX): the bytes go to a hidden temporary file in the target's directory, created with
// O_EXCL (so an existing file is never reused or clobbered), named
//     .<target file name>.tmp.<pid>.<counter>
// (a target name too long for that gets a shortened name with a hash: temporary_name below).
// commit() flushes it to disk (fsync), closes it and rename()s it over the target; rename within
// one file system is atomic. The directory is then fsync'ed so that the rename itself survives
// a crash (best effort: the new file is already in place, so a failure there is not reported).
// Until commit() returns the target is untouched; if commit() is never reached (an exception, an
// early return), the destructor removes the temporary file, and SIGINT, SIGTERM and SIGHUP
// remove every temporary file open at the time before the process ends as the signal asks.
// Temporaries of the same target left by a process that no longer exists (killed by SIGKILL,
// a crash) are removed when that target is next written.
//
// Targets: an absent path or a regular file is replaced; a symbolic link is followed and the file
// it names is replaced (the link stays); a directory, FIFO, device or socket is refused
// (InputError naming what it is), never replaced by a regular file.
//
// Every failure throws InputError(path, "<what failed>: <strerror text>") naming the target.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace prt {

class AtomicFile {
 public:
  // Creates the temporary file next to `path`. Throws InputError(path, ...) when the directory
  // does not exist, is not writable, or is not a directory.
  explicit AtomicFile(std::string path);
  // Removes the temporary file unless commit() succeeded. Never throws.
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  // Appends size bytes (size 0 is a no-op; data may then be null). Throws InputError on a
  // failed write (disk full, file size limit); the file is then unusable and must be dropped.
  void write(const void* data, std::size_t size);
  // Writes size bytes at byte `offset` of the file (pwrite: the append position of write() does
  // not move; a write past the end leaves a hole of zeros until it is filled). Same failures as
  // write(). Not thread-safe: concurrent callers serialise their calls.
  void write_at(const void* data, std::size_t size, std::uint64_t offset);
  // fsync, close, rename over the target. Throws InputError on failure (the temporary is then
  // removed and the target is untouched). Precondition: called once, after the last write().
  void commit();

  const std::string& path() const { return path_; }  // the target as given
  const std::string& temp_path() const { return temp_; }

 private:
  [[noreturn]] void fail(const std::string& what, int err);
  std::string path_, target_, temp_;  // target_: path_ with a symbolic link resolved
  int fd_ = -1;
  int slot_ = -1;  // the signal handler's record of temp_
  bool committed_ = false;
};

// The temporary file name (no directory) for a target file name and a process id and counter:
// ".<name>.tmp.<pid>.<counter>", or, when that could exceed 255 bytes (NAME_MAX) for some pid and
// counter, the name's first 64 bytes, "~" and a 16-digit hash of the whole name in place of
// <name>.
std::string temporary_name(const std::string& target_name, long pid, unsigned long counter);

// Whether process `pid` no longer exists (kill(pid, 0) fails with ESRCH): whose temporaries may
// be removed. False for a live process, one of another user, and pid <= 0 or this process.
bool process_gone(long pid);

// Writes size bytes to path through AtomicFile.
void write_file_atomically(const std::string& path, const void* data, std::size_t size);

// InputError(path, "is a <kind>, not a regular file") unless path names a regular file (a
// symbolic link is followed): a FIFO would block a reader forever and /dev/zero never ends. A
// missing file passes (the opener reports it).
void require_regular_input(const std::string& path);

// The read side of the project's binary files: a file descriptor opened read-only, closed on
// destruction. Throws InputError(path, "cannot open: <reason>"), and as require_regular_input
// for anything but a regular file (checked on the open descriptor, so a FIFO never blocks).
class ReadOnlyFd {
 public:
  explicit ReadOnlyFd(const std::string& path);
  ~ReadOnlyFd();
  ReadOnlyFd(const ReadOnlyFd&) = delete;
  ReadOnlyFd& operator=(const ReadOnlyFd&) = delete;
  int get() const { return fd_; }

  // Reads up to size bytes at offset (pread, retried on EINTR and short reads); returns how
  // many it got, fewer only at the end of the file. InputError(path, "cannot read: ...").
  std::size_t read_at(void* out, std::size_t size, std::uint64_t offset) const;

 private:
  std::string path_;
  int fd_;
};

}  // namespace prt

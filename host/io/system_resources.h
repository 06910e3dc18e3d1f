// What the operating system reports about this process and the machine (Linux): peak and
// current resident memory, the memory available to a new allocation, and the free space of the
// file system that will hold an output. Figures the system does not report are nullopt.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace prt {

// Peak resident memory of this process so far (getrusage ru_maxrss), in bytes.
std::uint64_t peak_rss_bytes();

// Resident memory of this process now (/proc/self/statm), in bytes; 0 when unreadable.
std::uint64_t current_rss_bytes();

// Bytes this process can still allocate without swapping: /proc/meminfo's MemAvailable, lowered
// to the cgroup v2 limit left (memory.max - memory.current) when one is set.
std::optional<std::uint64_t> available_memory_bytes();

// Free bytes for an unprivileged writer (statvfs f_bavail * f_frsize) on the file system of
// `output_path`'s directory (the current directory for a bare file name).
std::optional<std::uint64_t> available_disk_bytes(const std::string& output_path);

}  // namespace prt

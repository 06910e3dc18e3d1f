// NumPy .npz archives: a zip file of .npy members, as numpy.savez writes them (stored, not
// compressed), readable by numpy.load. docs/file-formats.md describes the layout.
//
// The zip is the plain PKZIP 2.0 subset: per member a local file header (method 0 "stored",
// CRC-32 from zlib, sizes, a fixed 1980-01-01 timestamp so that equal inputs give equal bytes),
// the member's bytes, then the central directory and its end record. No ZIP64: an archive or
// member of 4 GiB or more, or more than 65535 members, is refused.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "host/io/npy.h"

namespace prt::npz {

// Zip's 32-bit size and offset fields and 16-bit member count bound an archive without ZIP64.
inline constexpr std::uint64_t kMaxZipBytes = 0xffffffffull;
inline constexpr std::size_t kMaxMembers = 0xffff;

// One member: its name in the archive ("transfer.npy"; numpy.load's key drops ".npy") and bytes.
struct Member {
  std::string name;
  std::string bytes;
};

// The archive's bytes. InputError(subject, ...) when it would need ZIP64 (see above) or a name
// is empty, longer than 65535 bytes or repeated.
std::string encode(const std::string& subject, const std::vector<Member>& members);

// Writes encode(path, members) to path atomically (host/io/atomic_file.h).
void write(const std::string& path, const std::vector<Member>& members);

// The members of a zip written by encode(), in order (for tests and tools): stored members only,
// each CRC-32 checked. InputError(path, ...) for anything else (another compression method, a
// checksum mismatch, a truncated file).
std::vector<Member> read(const std::string& path);

}  // namespace prt::npz

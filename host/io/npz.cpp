#include "host/io/npz.h"

#include <zlib.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>

#include "host/core/error.h"
#include "host/io/atomic_file.h"

namespace prt::npz {

namespace {

constexpr std::uint32_t kLocalSignature = 0x04034b50, kCentralSignature = 0x02014b50,
                        kEndSignature = 0x06054b50;
constexpr std::uint16_t kVersion = 20;    // PKZIP 2.0: what a stored member needs
constexpr std::uint16_t kDosTime = 0;     // 00:00:00
constexpr std::uint16_t kDosDate = 0x21;  // 1980-01-01
constexpr std::size_t kLocalHeaderBytes = 30, kCentralHeaderBytes = 46, kEndBytes = 22;

void put16(std::string& out, std::uint32_t v) {
  out += static_cast<char>(v & 0xff);
  out += static_cast<char>((v >> 8) & 0xff);
}
void put32(std::string& out, std::uint32_t v) {
  put16(out, v & 0xffff);
  put16(out, v >> 16);
}
std::uint32_t get16(const std::string& s, std::size_t at) {
  return std::uint32_t(static_cast<unsigned char>(s[at])) |
         std::uint32_t(static_cast<unsigned char>(s[at + 1])) << 8;
}
std::uint32_t get32(const std::string& s, std::size_t at) {
  return get16(s, at) | get16(s, at + 2) << 16;
}

std::uint32_t crc_of(const std::string& bytes) {
  uLong crc = crc32(0L, Z_NULL, 0);
  const auto* p = reinterpret_cast<const Bytef*>(bytes.data());
  std::size_t left = bytes.size();
  while (left > 0) {  // zlib's length is a uInt
    const auto chunk = static_cast<uInt>(std::min<std::size_t>(left, 1u << 30));
    crc = crc32(crc, p, chunk);
    p += chunk;
    left -= chunk;
  }
  return static_cast<std::uint32_t>(crc);
}

// The fields a local header and a central directory entry share, from "version needed" on.
void common_fields(std::string& out, const Member& m, std::uint32_t crc) {
  put16(out, kVersion);  // version needed to extract
  put16(out, 0);         // flags
  put16(out, 0);         // method: stored
  put16(out, kDosTime);
  put16(out, kDosDate);
  put32(out, crc);
  put32(out, static_cast<std::uint32_t>(m.bytes.size()));  // compressed size
  put32(out, static_cast<std::uint32_t>(m.bytes.size()));  // uncompressed size
  put16(out, static_cast<std::uint32_t>(m.name.size()));
  put16(out, 0);  // extra field length
}

}  // namespace

std::string encode(const std::string& subject, const std::vector<Member>& members) {
  if (members.size() > kMaxMembers)
    throw InputError(subject, std::to_string(members.size()) + " members, more than a zip without "
                              "ZIP64 holds (" + std::to_string(kMaxMembers) + ")");
  std::set<std::string> names;
  std::uint64_t total = kEndBytes;
  for (const Member& m : members) {
    if (m.name.empty() || m.name.size() > 0xffff)
      throw InputError(subject, "zip member name of " + std::to_string(m.name.size()) + " bytes");
    if (!names.insert(m.name).second)
      throw InputError(subject, "zip member '" + m.name + "' twice");
    total += kLocalHeaderBytes + kCentralHeaderBytes + 2 * m.name.size() + m.bytes.size();
  }
  if (total > kMaxZipBytes)
    throw InputError(subject, "the archive would be " + std::to_string(total) +
                                  " bytes, 4 GiB or more (ZIP64 is not written): export --npy "
                                  "instead");
  std::string out, central;
  out.reserve(static_cast<std::size_t>(total));
  for (const Member& m : members) {
    const std::uint32_t crc = crc_of(m.bytes);
    const auto offset = static_cast<std::uint32_t>(out.size());
    put32(out, kLocalSignature);
    common_fields(out, m, crc);
    out += m.name;
    out += m.bytes;
    put32(central, kCentralSignature);
    put16(central, kVersion);  // version made by (MS-DOS attributes)
    common_fields(central, m, crc);
    put16(central, 0);  // comment length
    put16(central, 0);  // disk number
    put16(central, 0);  // internal attributes
    put32(central, 0);  // external attributes
    put32(central, offset);
    central += m.name;
  }
  const auto central_offset = static_cast<std::uint32_t>(out.size());
  out += central;
  put32(out, kEndSignature);
  put16(out, 0);  // this disk
  put16(out, 0);  // disk of the central directory
  put16(out, static_cast<std::uint32_t>(members.size()));
  put16(out, static_cast<std::uint32_t>(members.size()));
  put32(out, static_cast<std::uint32_t>(central.size()));
  put32(out, central_offset);
  put16(out, 0);  // comment length
  return out;
}

void write(const std::string& path, const std::vector<Member>& members) {
  const std::string bytes = encode(path, members);
  write_file_atomically(path, bytes.data(), bytes.size());
}

std::vector<Member> read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open");
  const std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<Member> members;
  std::size_t at = 0;
  while (at + 4 <= s.size() && get32(s, at) == kLocalSignature) {
    if (at + kLocalHeaderBytes > s.size()) throw InputError(path, "truncated zip local header");
    if (get16(s, at + 8) != 0) throw InputError(path, "a zip member is not stored (compressed)");
    const std::uint32_t crc = get32(s, at + 14), size = get32(s, at + 18);
    const std::size_t name_len = get16(s, at + 26), extra_len = get16(s, at + 28);
    const std::size_t data = at + kLocalHeaderBytes + name_len + extra_len;
    if (data + size > s.size()) throw InputError(path, "truncated zip member");
    Member m{s.substr(at + kLocalHeaderBytes, name_len), s.substr(data, size)};
    if (crc_of(m.bytes) != crc)
      throw InputError(path, "zip member '" + m.name + "': CRC-32 mismatch (corrupted)");
    members.push_back(std::move(m));
    at = data + size;
  }
  if (at + 4 > s.size() || get32(s, at) != kCentralSignature)
    throw InputError(path, "not a zip written by prt (no central directory after the members)");
  return members;
}

}  // namespace prt::npz

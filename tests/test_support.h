// Helpers shared by the tests that write files: a per-test temporary directory, whole-file reads
// and writes, little-endian field access and resealing of the .prtb/.cpca framing, and checks
// that a call throws InputError or InternalError with a given message. Header-only; every test
// target has the repository root on its include path.
#pragma once

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <bit>
#include <csignal>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <iterator>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "host/core/error.h"

namespace prt::test {

// ---- Files ---------------------------------------------------------------------------------

// The whole content of `path` ("" when it cannot be opened).
inline std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Creates or truncates `path` and writes exactly `bytes` to it.
inline void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// The names (not paths) of the entries of `dir`, sorted.
inline std::vector<std::string> files(const std::filesystem::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// Where tests write: $PRT_TEST_TMP (set by ctest) when set and non-empty, else the system
// temporary directory.
inline std::filesystem::path temp_root() {
  const char* base = std::getenv("PRT_TEST_TMP");
  return base && *base ? std::filesystem::path(base) : std::filesystem::temp_directory_path();
}

// A fixture giving each test a fresh, empty directory dir_ = <temp_root>/<prefix>-<pid>-<test>.
// TearDown makes every directory below it writable again (tests lock some) and removes it unless
// the test failed (then it is kept for inspection).
class TempDirTest : public ::testing::Test {
 protected:
  explicit TempDirTest(std::string prefix) : prefix_(std::move(prefix)) {}

  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = temp_root() / (prefix_ + "-" + std::to_string(::getpid()) + "-" + info->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override {
    namespace fs = std::filesystem;
    std::error_code ec;
    fs::permissions(dir_, fs::perms::owner_all, fs::perm_options::add, ec);
    for (auto it = fs::recursive_directory_iterator(dir_, ec);
         !ec && it != fs::recursive_directory_iterator(); it.increment(ec))
      if (fs::is_directory(it->symlink_status(ec)))  // before the iterator descends into it
        fs::permissions(it->path(), fs::perms::owner_all, fs::perm_options::add, ec);
    if (!HasFailure()) fs::remove_all(dir_, ec);
  }

  // The path of `name` inside dir_.
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  static std::vector<std::string> files(const std::filesystem::path& dir) {
    return prt::test::files(dir);
  }
  // The sorted names of the entries of dir_.
  std::vector<std::string> files() const { return files(dir_); }

  // Writes with `write` (which writes through AtomicFile) into targets that cannot be created or
  // replaced: a directory without write permission (checked only where permissions are enforced,
  // i.e. not as root), a parent that is a regular file, a missing parent, and a target that is a
  // directory (refused before a temporary is made). Expects the
  // documented InputError for each and nothing left behind: dir_ holds exactly locked/, plain
  // and taken.<ext>/ (with only inside/) afterwards.
  void expect_unwritable_targets_leave_nothing(
      const std::string& ext, const std::function<void(const std::string&)>& write);

  // Runs `write` (which replaces the file `target` in dir_ through AtomicFile with one larger
  // than 1000 bytes) under a 1000-byte file size limit (run_under_file_size_limit). Expects
  // InputError "<target>: cannot write: File too large", `target` still holding exactly
  // `before`, and no temporary left: dir_ holds only `target`.
  void expect_cut_write_keeps_target(const std::string& target, const std::string& before,
                                     const std::function<void()>& write);

  std::filesystem::path dir_;

 private:
  std::string prefix_;
};

// ---- Expected exceptions -------------------------------------------------------------------

// Expects fn to throw InputError whose subject is `subject` and whose message contains `needle`.
template <class Fn>
void expect_input_error(Fn fn, const std::string& subject, const std::string& needle) {
  try {
    fn();
    ADD_FAILURE() << "no exception; expected one containing '" << needle << "'";
  } catch (const InputError& e) {
    EXPECT_EQ(e.subject(), subject) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos)
        << "message: " << e.what() << "\nexpected to contain: " << needle;
  }
}

// Expects fn to throw InternalError whose message contains `needle`.
template <class Fn>
void expect_internal_error(Fn fn, const std::string& needle) {
  try {
    fn();
    ADD_FAILURE() << "no exception; expected InternalError containing '" << needle << "'";
  } catch (const InternalError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos)
        << "message: " << e.what() << "\nexpected to contain: " << needle;
  }
}

// Expects `message` to contain every needle; `what` says which case failed.
inline void expect_contains_all(const std::string& message,
                                std::initializer_list<std::string> needles,
                                const std::string& what = "") {
  for (const std::string& needle : needles)
    EXPECT_NE(message.find(needle), std::string::npos)
        << what << "\nmessage: " << message << "\nexpected to contain: " << needle;
}

// Runs fn with the soft file size limit (RLIMIT_FSIZE) lowered to `limit` bytes and SIGXFSZ
// ignored, so that a write(2) past the limit fails with EFBIG instead of killing the process;
// restores both afterwards. *threw tells whether fn threw InputError, *message is its what().
// Fails fatally (use ASSERT_NO_FATAL_FAILURE) when the limit cannot be read or set.
inline void run_under_file_size_limit(rlim_t limit, const std::function<void()>& fn, bool* threw,
                                      std::string* message) {
  *threw = false;
  message->clear();
  rlimit old_limit{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old_limit), 0);
  void (*old_handler)(int) = std::signal(SIGXFSZ, SIG_IGN);
  rlimit low = old_limit;
  low.rlim_cur = limit;
  if (::setrlimit(RLIMIT_FSIZE, &low) != 0) {
    std::signal(SIGXFSZ, old_handler);
    FAIL() << "setrlimit(RLIMIT_FSIZE) failed";
  }
  try {
    fn();
  } catch (const InputError& e) {
    *threw = true;
    *message = e.what();
  }
  const int restored = ::setrlimit(RLIMIT_FSIZE, &old_limit);
  std::signal(SIGXFSZ, old_handler);
  ASSERT_EQ(restored, 0);
}

inline void TempDirTest::expect_unwritable_targets_leave_nothing(
    const std::string& ext, const std::function<void(const std::string&)>& write) {
  namespace fs = std::filesystem;
  const std::string name = "x." + ext, taken = "taken." + ext;
  // Root ignores permission bits: the locked case is checked only as an ordinary user.
  const fs::path locked = dir_ / "locked";
  fs::create_directories(locked);
  fs::permissions(locked, fs::perms::owner_read | fs::perms::owner_exec);
  if (::access(locked.c_str(), W_OK) != 0) {
    const std::string p = (locked / name).string();
    expect_input_error([&] { write(p); }, p, "cannot create file: Permission denied");
    EXPECT_TRUE(files(locked).empty());
  }
  fs::permissions(locked, fs::perms::owner_all);
  // The "directory" is a regular file.
  write_bytes(path("plain"), "not a directory");
  expect_input_error([&] { write(path("plain/" + name)); }, path("plain/" + name),
                     "cannot create file: Not a directory");
  // The directory does not exist.
  expect_input_error([&] { write(path("none/" + name)); }, path("none/" + name),
                     "cannot create file: No such file or directory");
  // The target is a directory: refused before any temporary is made.
  fs::create_directories(dir_ / taken / "inside");
  expect_input_error([&] { write(path(taken)); }, path(taken),
                     "is a directory, not a regular file: refusing to replace it");
  EXPECT_EQ(files(), (std::vector<std::string>{"locked", "plain", taken}));
  EXPECT_EQ(files(dir_ / taken), std::vector<std::string>{"inside"});
}

inline void TempDirTest::expect_cut_write_keeps_target(const std::string& target,
                                                       const std::string& before,
                                                       const std::function<void()>& write) {
  bool threw = false;
  std::string message;
  ASSERT_NO_FATAL_FAILURE(run_under_file_size_limit(1000, write, &threw, &message));
  EXPECT_TRUE(threw);
  EXPECT_NE(message.find(target + ": cannot write: File too large"), std::string::npos) << message;
  EXPECT_EQ(read_bytes(target), before);
  EXPECT_EQ(files(), std::vector<std::string>{std::filesystem::path(target).filename().string()});
}

// A TempDirTest for a reader of a binary format: read_error writes bytes to the file
// `damaged_name` in dir_ and expects `read` to throw InputError whose subject is that path (and,
// with `prefixed`, whose message starts with "<path>: ").
class DamagedFileTest : public TempDirTest {
 protected:
  using Reader = std::function<void(const std::string&)>;
  DamagedFileTest(std::string prefix, std::string damaged_name, std::string reader_name,
                  Reader read, bool prefixed)
      : TempDirTest(std::move(prefix)),
        damaged_name_(std::move(damaged_name)),
        reader_name_(std::move(reader_name)),
        read_(std::move(read)),
        prefixed_(prefixed) {}

  // The message of the InputError the reader throws on `bytes` ("" and a test failure when it
  // throws nothing).
  std::string read_error(const std::string& bytes) {
    const std::string p = path(damaged_name_);
    write_bytes(p, bytes);
    try {
      read_(p);
    } catch (const InputError& e) {
      EXPECT_EQ(e.subject(), p);
      if (prefixed_) {
        EXPECT_EQ(std::string(e.what()).rfind(p + ": ", 0), 0u) << e.what();
      }
      return e.what();
    }
    ADD_FAILURE() << reader_name_ << " accepted the damaged file";
    return "";
  }
  // Expects the reader to fail on `bytes` with a message containing every needle.
  void expect_read_error(const std::string& bytes, std::initializer_list<std::string> needles,
                         const std::string& what = "") {
    expect_contains_all(read_error(bytes), needles, what);
  }
  void expect_read_error(const std::string& bytes, const std::string& needle,
                         const std::string& what = "") {
    expect_read_error(bytes, {needle}, what);
  }
  // For the framed formats (see kPrefix below): every byte of good's header section and its CRC
  // flipped with masks 0x01, 0x80 and 0xff (one at a time) must give `needle`.
  void expect_flipped_header_bytes_rejected(const std::string& good, const std::string& needle);
  // Every byte of good's payload and its CRC flipped with mask 0x10 must give `needle`.
  void expect_flipped_payload_bytes_rejected(const std::string& good, const std::string& needle);

 private:
  std::string damaged_name_, reader_name_;
  Reader read_;
  bool prefixed_;
};

// ---- Little-endian fields and the .prtb/.cpca framing --------------------------------------

inline std::uint32_t get_u32(const std::string& b, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i)
    v = v << 8 | static_cast<unsigned char>(b[at + static_cast<std::size_t>(i)]);
  return v;
}
inline std::uint64_t get_u64(const std::string& b, std::size_t at) {
  return std::uint64_t{get_u32(b, at)} | std::uint64_t{get_u32(b, at + 4)} << 32;
}
inline double get_f64(const std::string& b, std::size_t at) {
  return std::bit_cast<double>(get_u64(b, at));
}
inline void put_u32(std::string& b, std::size_t at, std::uint32_t v) {
  for (std::size_t i = 0; i < 4; ++i) b[at + i] = static_cast<char>(v >> (8 * i));
}
inline void put_u64(std::string& b, std::size_t at, std::uint64_t v) {
  put_u32(b, at, static_cast<std::uint32_t>(v));
  put_u32(b, at + 4, static_cast<std::uint32_t>(v >> 32));
}
inline void put_f64(std::string& b, std::size_t at, double v) {
  put_u64(b, at, std::bit_cast<std::uint64_t>(v));
}

// CRC-32 (zlib's) of the bytes [begin, end) of b.
inline std::uint32_t crc(const std::string& b, std::size_t begin, std::size_t end) {
  return static_cast<std::uint32_t>(
      crc32_z(0, reinterpret_cast<const Bytef*>(b.data()) + begin, end - begin));
}

// The framing .prtb and .cpca share (docs/file-formats.md): a 16-byte prefix (8-byte magic,
// u32 version, u32 header size H), the header section, its CRC over [0, 16 + H), the payload
// and the payload's CRC as the last 4 bytes.
inline constexpr std::size_t kPrefix = 16;
inline std::size_t header_bytes(const std::string& b) { return get_u32(b, 12); }
inline std::size_t payload_offset(const std::string& b) { return kPrefix + header_bytes(b) + 4; }
// Recomputes the checksums after a deliberate edit, so that the reader's value checks (not its
// checksum checks) are what the edited file exercises.
inline void reseal_header(std::string& b) {
  put_u32(b, kPrefix + header_bytes(b), crc(b, 0, kPrefix + header_bytes(b)));
}
inline void reseal_payload(std::string& b) {
  put_u32(b, b.size() - 4, crc(b, payload_offset(b), b.size() - 4));
}

// The version 1 file of a version 2 .prtb or .cpca file: version 1 is version 2 without the
// 4-byte up axis field, which version 2 stores at absolute offset `up_at`, just before the
// header's `strings` length-prefixed strings. Builds the version 1 header section (the fields
// before up_at, the strings, zero padding to a 16-byte aligned payload), its size, version and
// CRC; the payload and its CRC are copied unchanged.
// A file of an older version made from a newer one: the header without the `bytes` bytes of
// fields at `at` (the `strings` length-prefixed strings follow them), re-padded and resealed,
// with version `version`; the payload unchanged.
inline std::string without_header_fields(const std::string& newer, std::size_t at,
                                         std::size_t bytes, int strings, std::uint32_t version) {
  std::size_t end = at + bytes;  // past the strings
  for (int i = 0; i < strings; ++i) end += 4 + get_u32(newer, end);
  std::string out = newer.substr(0, at) + newer.substr(at + bytes, end - at - bytes);
  while ((out.size() + 4) % 16 != 0) out.push_back('\0');
  put_u32(out, 8, version);
  put_u32(out, 12, static_cast<std::uint32_t>(out.size() - kPrefix));
  out += std::string(4, '\0');
  reseal_header(out);
  return out + newer.substr(payload_offset(newer));
}

// A version 1 file made from a version 2 one: the header without its up field at up_at.
inline std::string version1_of(const std::string& v2, std::size_t up_at, int strings) {
  return without_header_fields(v2, up_at, 4, strings, 1);
}

inline void DamagedFileTest::expect_flipped_header_bytes_rejected(const std::string& good,
                                                                  const std::string& needle) {
  for (std::size_t at = kPrefix; at < payload_offset(good); ++at)
    for (int mask : {0x01, 0x80, 0xff}) {
      std::string bad = good;
      bad[at] = static_cast<char>(bad[at] ^ mask);
      expect_read_error(bad, needle, "byte " + std::to_string(at));
    }
}

inline void DamagedFileTest::expect_flipped_payload_bytes_rejected(const std::string& good,
                                                                   const std::string& needle) {
  for (std::size_t at = payload_offset(good); at < good.size(); ++at) {
    std::string bad = good;
    bad[at] = static_cast<char>(bad[at] ^ 0x10);
    expect_read_error(bad, needle, "byte " + std::to_string(at));
  }
}

// ---- Values --------------------------------------------------------------------------------

// Whether a and b hold the same elements bit for bit (NaN payloads and signed zeros included).
template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

}  // namespace prt::test

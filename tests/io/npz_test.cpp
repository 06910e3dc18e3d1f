// The .npz writer: a zip of stored .npy members that its reader (and NumPy, tests/cli/
// pifu_test.py) reads back, with the PKZIP layout fields where the format puts them.
#include "host/io/npz.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <filesystem>
#include <string>
#include <vector>

#include "host/core/error.h"
#include "tests/test_support.h"

namespace prt {
namespace {

using namespace prt::test;

class NpzTest : public TempDirTest {
 protected:
  NpzTest() : TempDirTest("npz_test") {}
};

std::vector<npz::Member> sample() {
  const double values[3] = {1.5, -2, 3};
  const std::string json = R"({"kind": "diffuse"})";
  return {{"a.npy", npy::encode(npy::kFloat64, values, {3})},
          {"header.npy", npy::encode(npy::kUint8, json.data(), {json.size()})},
          {"empty.npy", npy::encode(npy::kFloat32, nullptr, {0, 3})}};
}

TEST_F(NpzTest, RoundTripsAndIsAtomic) {
  const std::string path = (dir_ / "x.npz").string();
  npz::write(path, sample());
  const std::vector<npz::Member> back = npz::read(path);
  ASSERT_EQ(back.size(), 3u);
  for (std::size_t i = 0; i < back.size(); ++i) {
    EXPECT_EQ(back[i].name, sample()[i].name);
    EXPECT_EQ(back[i].bytes, sample()[i].bytes);
  }
  EXPECT_EQ(read_bytes(path), npz::encode(path, sample()));
  EXPECT_EQ(files(dir_), std::vector<std::string>{"x.npz"});  // no temporary left
}

TEST_F(NpzTest, ZipLayout) {
  const std::vector<npz::Member> m = sample();
  const std::string z = npz::encode("t", m);
  EXPECT_EQ(get_u32(z, 0), 0x04034b50u);          // local file header
  EXPECT_EQ(z.substr(30, 5), "a.npy");            // its name
  EXPECT_EQ(get_u32(z, 14),                       // CRC-32 of the stored bytes (zlib's)
            static_cast<std::uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(m[0].bytes.data()),
                                             static_cast<uInt>(m[0].bytes.size()))));
  EXPECT_EQ(get_u32(z, 18), m[0].bytes.size());   // compressed = uncompressed size: stored
  const std::size_t end = z.size() - 22;          // end of central directory record
  EXPECT_EQ(get_u32(z, end), 0x06054b50u);
  EXPECT_EQ(z[end + 10], 3);                      // member count
  EXPECT_EQ(get_u32(z, get_u32(z, end + 16)), 0x02014b50u);  // the central directory's offset
}

TEST_F(NpzTest, RefusesBadMembersAndCorruption) {
  std::vector<npz::Member> twice = sample();
  twice.push_back(twice.front());
  expect_input_error([&] { npz::encode("t.npz", twice); }, "t.npz", "twice");
  expect_input_error([&] { npz::encode("t.npz", {{"", "x"}}); }, "t.npz", "name");
  const std::string path = (dir_ / "bad.npz").string();
  std::string bytes = npz::encode(path, sample());
  bytes[40] = static_cast<char>(bytes[40] ^ 1);  // inside a.npy's data
  write_bytes(path, bytes);
  expect_input_error([&] { npz::read(path); }, path, "CRC-32 mismatch");
}

TEST_F(NpzTest, UnwritableTargetsLeaveNothing) {
  expect_unwritable_targets_leave_nothing("npz",
                                          [](const std::string& p) { npz::write(p, sample()); });
}

}  // namespace
}  // namespace prt

// Tests for host/io/npy.h: the header block NumPy's format 1.0 defines (magic, version, length, dict,
// padding to 64 bytes), write/read round trips for float32 and uint32 arrays of every rank
// (including 0-d and empty arrays), the header variants other writers produce, and every kind of
// bad file (wrong magic, other versions, truncation anywhere, malformed dicts, unsupported dtypes,
// Fortran order, data of the wrong size) giving an InputError that names the file and the
// problem. Files are written under $PRT_TEST_TMP (set by ctest) or the system temporary directory.
#include "host/io/npy.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "host/core/error.h"
#include "tests/test_support.h"

namespace {

namespace fs = std::filesystem;
using prt::InputError;
using prt::test::expect_input_error;
using prt::test::read_bytes;
using prt::test::write_bytes;

class NpyTest : public prt::test::TempDirTest {
 protected:
  NpyTest() : TempDirTest("npy_test") {}
};

// A .npy file with an arbitrary dict text (padded with spaces and '\n' to 64 bytes) and data.
std::string make_npy(const std::string& dict, const std::string& data, unsigned char major = 1,
                     unsigned char minor = 0) {
  std::string text = dict;
  while ((10 + text.size() + 1) % 64 != 0) text += ' ';
  text += '\n';
  std::string out = "\x93NUMPY";
  out += static_cast<char>(major);
  out += static_cast<char>(minor);
  out += static_cast<char>(text.size() & 0xff);
  out += static_cast<char>(text.size() >> 8);
  return out + text + data;
}

std::string zeros(std::size_t n) { return std::string(n, '\0'); }

prt::npy::Header parse(const std::string& block) {
  return prt::npy::parse_header("test", reinterpret_cast<const unsigned char*>(block.data()),
                                block.size());
}

// ---- The header block --------------------------------------------------------------------------

TEST(NpyHeader, MatchesTheFormatByteForByte) {
  const std::string block = prt::npy::format_header("<f4", {2, 3});
  const std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }";
  // 10 preamble + 59 dict + 1 newline = 70 bytes, padded to the next multiple of 64.
  ASSERT_EQ(block.size(), 128u);
  EXPECT_EQ(block.substr(0, 6), "\x93NUMPY");
  EXPECT_EQ(block[6], 1);  // major
  EXPECT_EQ(block[7], 0);  // minor
  const std::size_t header_len = static_cast<unsigned char>(block[8]) |
                                 static_cast<std::size_t>(static_cast<unsigned char>(block[9]))
                                     << 8;
  EXPECT_EQ(header_len, block.size() - 10);
  EXPECT_EQ(block.substr(10, dict.size()), dict);
  EXPECT_EQ(block.back(), '\n');
  for (std::size_t i = 10 + dict.size(); i + 1 < block.size(); ++i) EXPECT_EQ(block[i], ' ') << i;
}

TEST(NpyHeader, ShapeIsWrittenAsAPythonTuple) {
  auto dict = [](const std::vector<std::size_t>& shape) {
    const std::string block = prt::npy::format_header("<u4", shape);
    return block.substr(10, block.find('}') - 10 + 1);
  };
  EXPECT_EQ(dict({}), "{'descr': '<u4', 'fortran_order': False, 'shape': (), }");
  EXPECT_EQ(dict({5}), "{'descr': '<u4', 'fortran_order': False, 'shape': (5,), }");
  EXPECT_EQ(dict({0, 3}), "{'descr': '<u4', 'fortran_order': False, 'shape': (0, 3), }");
  EXPECT_EQ(dict({7, 3, 16, 25}),
            "{'descr': '<u4', 'fortran_order': False, 'shape': (7, 3, 16, 25), }");
}

// Every header, whatever the digits of its shape, is a multiple of 64 bytes and parses back.
TEST(NpyHeader, IsAlignedTo64AndParsesBack) {
  std::vector<std::vector<std::size_t>> shapes = {{}, {0}, {1}, {3, 3}, {100000, 3}};
  for (std::size_t digits = 1; digits <= 19; ++digits) {  // 1 to 19 digits, 1 to 4 axes
    std::size_t extent = 1;
    for (std::size_t d = 1; d < digits; ++d) extent *= 10;
    for (std::size_t rank = 1; rank <= 4; ++rank)
      shapes.push_back(std::vector<std::size_t>(rank, extent));
  }
  for (const auto& shape : shapes) {
    for (const char* dtype : {prt::npy::kFloat32, prt::npy::kUint32}) {
      const std::string block = prt::npy::format_header(dtype, shape);
      EXPECT_EQ(block.size() % prt::npy::kHeaderAlign, 0u) << block;
      EXPECT_LT(block.size() - (block.find('}') + 1), prt::npy::kHeaderAlign + 1) << block;
      long double bytes = 4;
      for (std::size_t extent : shape) bytes *= static_cast<long double>(extent);
      if (bytes > static_cast<long double>(std::numeric_limits<std::size_t>::max())) {
        expect_input_error([&] { parse(block); }, "test", "is too large");
        continue;
      }
      const prt::npy::Header h = parse(block);
      EXPECT_EQ(h.dtype, dtype);
      EXPECT_EQ(h.shape, shape);
      EXPECT_EQ(h.data_offset, block.size());
    }
  }
}

TEST(NpyHeader, ParsesTheVariantsOtherWritersProduce) {
  struct Case {
    std::string dict, dtype;
    std::vector<std::size_t> shape;
  };
  const Case cases[] = {
      // NumPy's own form, including its extra growth-axis padding (spaces before the newline).
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }                    ",
       "<f4",
       {2, 3}},
      {"{\"descr\": \"<u4\", \"fortran_order\": False, \"shape\": (4,)}", "<u4", {4}},
      {"{'shape': (1, 2, 3), 'descr': '<u4', 'fortran_order': False}", "<u4", {1, 2, 3}},
      {"{  'descr' : '<f4' ,'fortran_order':False,'shape':( 5 , 6 , ) , }", "<f4", {5, 6}},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': ()}", "<f4", {}},
  };
  for (const Case& c : cases) {
    const prt::npy::Header h = parse(make_npy(c.dict, ""));
    EXPECT_EQ(h.dtype, c.dtype) << c.dict;
    EXPECT_EQ(h.shape, c.shape) << c.dict;
  }
  // NumPy pads a full 64 bytes when the header is already aligned; any padding length is valid.
  std::string block = make_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), }", "");
  block.insert(block.size() - 1, std::string(64, ' '));
  block[8] = static_cast<char>(block.size() - 10);
  EXPECT_EQ(parse(block).data_offset, block.size());
}

TEST(NpyHeader, RejectsMalformedDictsNamingTheProblem) {
  struct Case {
    std::string dict, needle;
  };
  const Case cases[] = {
      {"['descr', '<f4']", "malformed .npy header: expected the header dict to start"},
      {"{'descr': '<f4', 'fortran_order': False}", "missing key 'shape'"},
      {"{'fortran_order': False, 'shape': (1,)}", "missing key 'descr'"},
      {"{'descr': '<f4', 'shape': (1,)}", "missing key 'fortran_order'"},
      {"{'descr': '<f4', 'descr': '<f4', 'fortran_order': False, 'shape': (1,)}",
       "duplicate key 'descr'"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (1,), 'extra': 1}",
       "unexpected key 'extra'"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (3)}", "is not a tuple"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (3, -1)}", "non-negative integer"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (3 4)}", "expected ',' or ')'"},
      {"{'descr': '<f4', 'fortran_order': 0, 'shape': (3,)}", "True or False"},
      {"{'descr': '<f4', 'fortran_order': True, 'shape': (3,)}",
       "unsupported .npy layout: Fortran order"},
      {"{'descr': '<f2', 'fortran_order': False, 'shape': (3,)}", "unsupported .npy dtype '<f2'"},
      {"{'descr': '>f4', 'fortran_order': False, 'shape': (3,)}", "unsupported .npy dtype '>f4'"},
      {"{'descr': '<f4, 'fortran_order': False, 'shape': (3,)}", "malformed .npy header"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (3,)} x", "unexpected characters"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999999,)}",
       "overflows"},
      {"{'descr': '<f4', 'fortran_order': False, 'shape': (4294967296, 4294967296)}", "too large"},
  };
  for (const Case& c : cases)
    expect_input_error([&] { parse(make_npy(c.dict, "")); }, "test", c.needle);
}

TEST(NpyHeader, RejectsWrongMagicVersionAndTruncation) {
  const std::string good = prt::npy::format_header("<f4", {2});
  expect_input_error([&] { parse("PK\x03\x04 not numpy"); }, "test", "not a NumPy .npy file");
  std::string bad_version = good;
  bad_version[6] = 2;
  expect_input_error([&] { parse(bad_version); }, "test", "unsupported .npy format version 2.0");
  // Every cut inside the preamble or the header is reported as truncated.
  for (std::size_t n = 0; n < good.size(); ++n)
    expect_input_error([&] { parse(good.substr(0, n)); }, "test", "truncated");
  std::string no_newline = good;
  no_newline.back() = ' ';
  expect_input_error([&] { parse(no_newline); }, "test", "does not end with a newline");
}

// ---- Files
// ----------------------------------------------------------------------------------------

// A set written by write_npy_set moves into place whole; the staging directory of an export
// that died (its process gone) is removed by the next one, a live process's is left alone.
TEST_F(NpyTest, ASetMovesIntoPlaceAndDeadStagingIsRemoved) {
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ASSERT_GT(child, 0);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  const std::string dead = ".prt-export.tmp." + std::to_string(child);
  const std::string alive = ".prt-export.tmp.1";  // pid 1 always exists
  fs::create_directories(dir_ / dead);
  fs::create_directories(dir_ / alive);
  write_bytes(path(dead + "/left.npy"), "partial");
  const std::vector<float> a = {1, 2, 3};
  const std::vector<prt::NpyExport> written =
      prt::write_npy_set(dir_.string(), [&](const std::string& staging) {
        std::vector<prt::NpyExport> w = {{staging + "/a.npy", prt::npy::kFloat32, {3}}};
        prt::npy::write_f32(w[0].path, a.data(), w[0].shape);
        return w;
      });
  ASSERT_EQ(written.size(), 1u);
  EXPECT_EQ(written[0].path, path("a.npy"));
  EXPECT_EQ(prt::npy::read(path("a.npy")).f32(), a);
  EXPECT_EQ(files(), (std::vector<std::string>{alive, "a.npy"}));
}

TEST_F(NpyTest, Float32RoundTripIsBitExact) {
  const std::vector<float> values = {0.0f,
                                     -0.0f,
                                     1.0f,
                                     -2.5f,
                                     3.4028235e38f,
                                     1.4e-45f,
                                     std::numeric_limits<float>::quiet_NaN(),
                                     std::numeric_limits<float>::infinity()};
  const std::string file = path("a.npy");
  prt::npy::write_f32(file, values.data(), {2, 4});
  const prt::npy::Array a = prt::npy::read(file);
  EXPECT_EQ(a.dtype, "<f4");
  EXPECT_EQ(a.shape, (std::vector<std::size_t>{2, 4}));
  EXPECT_EQ(a.elements(), 8u);
  ASSERT_EQ(a.bytes.size(), values.size() * 4);
  EXPECT_EQ(std::memcmp(a.bytes.data(), values.data(), a.bytes.size()), 0);
  EXPECT_EQ(read_bytes(file).size(), 128u + 32u);
  EXPECT_EQ(a.f32().size(), values.size());
  EXPECT_EQ(a.f32()[3], -2.5f);
  EXPECT_TRUE(std::signbit(a.f32()[1]));
}

TEST_F(NpyTest, Uint32RoundTrip) {
  std::vector<std::uint32_t> values(3 * 5);
  for (std::size_t i = 0; i < values.size(); ++i)
    values[i] = static_cast<std::uint32_t>(i * 2654435761u);  // spread over all 32 bits
  values.back() = 0xffffffffu;
  const std::string file = path("i.npy");
  prt::npy::write_u32(file, values.data(), {5, 3});
  const prt::npy::Array a = prt::npy::read(file);
  EXPECT_EQ(a.dtype, "<u4");
  EXPECT_EQ(a.shape, (std::vector<std::size_t>{5, 3}));
  EXPECT_EQ(a.u32(), values);
  // Little-endian on disk: the first element's low byte comes first after the header.
  const std::string bytes = read_bytes(file);
  const std::uint32_t v1 = values[1];
  EXPECT_EQ(static_cast<unsigned char>(bytes[128 + 4]), v1 & 0xff);
  EXPECT_EQ(static_cast<unsigned char>(bytes[128 + 7]), v1 >> 24);
  EXPECT_THROW(a.f32(), prt::InternalError);
}

// The PIFu files' dtypes (float64, int64) and the .npz header's bytes (uint8, NumPy's '|u1').
TEST_F(NpyTest, Float64Int64AndUint8RoundTrip) {
  const std::vector<double> d = {0.1, -1e300, 5e-324, 1.0 / 3};
  prt::npy::write_f64(path("d.npy"), d.data(), {2, 2});
  const prt::npy::Array a = prt::npy::read(path("d.npy"));
  EXPECT_EQ(a.dtype, "<f8");
  EXPECT_EQ(a.f64(), d);
  const std::vector<std::int64_t> i = {-1, 0, std::numeric_limits<std::int64_t>::max()};
  prt::npy::write_i64(path("i.npy"), i.data(), {3});
  EXPECT_EQ(prt::npy::read(path("i.npy")).i64(), i);
  EXPECT_THROW(prt::npy::read(path("i.npy")).f64(), prt::InternalError);
  const std::string text = "{}";
  prt::npy::write(path("u.npy"), prt::npy::kUint8, text.data(), {text.size()});
  const prt::npy::Array u = prt::npy::read(path("u.npy"));
  EXPECT_EQ(u.dtype, "|u1");
  EXPECT_EQ(std::string(u.bytes.begin(), u.bytes.end()), text);
  EXPECT_EQ(prt::npy::item_bytes("<f8"), 8u);
  EXPECT_EQ(prt::npy::item_bytes("<f2"), 0u);
}

TEST_F(NpyTest, EmptyAndZeroDimensionalArrays) {
  prt::npy::write_f32(path("empty.npy"), nullptr, {0, 3});
  const prt::npy::Array empty = prt::npy::read(path("empty.npy"));
  EXPECT_EQ(empty.shape, (std::vector<std::size_t>{0, 3}));
  EXPECT_EQ(empty.elements(), 0u);
  EXPECT_TRUE(empty.bytes.empty());
  EXPECT_EQ(read_bytes(path("empty.npy")).size(), 128u);

  const float scalar = 42.0f;
  prt::npy::write_f32(path("scalar.npy"), &scalar, {});
  const prt::npy::Array s = prt::npy::read(path("scalar.npy"));
  EXPECT_TRUE(s.shape.empty());
  EXPECT_EQ(s.elements(), 1u);
  EXPECT_EQ(s.f32(), std::vector<float>{42.0f});
}

TEST_F(NpyTest, ReadRejectsDataOfTheWrongSizeWithBothSizes) {
  const std::string header = prt::npy::format_header("<f4", {2, 3});
  write_bytes(path("short.npy"), header + zeros(23));
  expect_input_error([&] { prt::npy::read(path("short.npy")); }, path("short.npy"),
                     "truncated .npy data: shape (2, 3) of '<f4' needs 24 bytes after the "
                     "128-byte header, the file has 23");
  write_bytes(path("long.npy"), header + zeros(25));
  expect_input_error([&] { prt::npy::read(path("long.npy")); }, path("long.npy"),
                     "needs 24 bytes after the 128-byte header, the file has 25");
  write_bytes(path("empty.npy"), "");
  expect_input_error([&] { prt::npy::read(path("empty.npy")); }, path("empty.npy"), "empty file");
}

// A written file cut at every length is reported as truncated, never read as a smaller array.
TEST_F(NpyTest, EveryTruncationOfAWrittenFileIsReported) {
  const std::vector<float> values = {1, 2, 3, 4, 5, 6};
  prt::npy::write_f32(path("full.npy"), values.data(), {3, 2});
  const std::string full = read_bytes(path("full.npy"));
  for (std::size_t n = 1; n < full.size(); ++n) {
    write_bytes(path("cut.npy"), full.substr(0, n));
    expect_input_error([&] { prt::npy::read(path("cut.npy")); }, path("cut.npy"), "truncated");
  }
}

TEST_F(NpyTest, CorruptedHeaderBytesFailClearly) {
  const std::vector<std::uint32_t> values = {1, 2, 3};
  prt::npy::write_u32(path("ok.npy"), values.data(), {3});
  const std::string good = read_bytes(path("ok.npy"));
  struct Case {
    std::size_t at;
    char byte;
    std::string needle;
  };
  const Case cases[] = {
      {0, 'X', "not a NumPy .npy file"},
      {6, 3, "unsupported .npy format version 3.0"},
      {good.find("'<u4'") + 2, 'i', "unsupported .npy dtype '<i4'"},
      {good.find("False"), 'T', "True or False"},
      {good.find("(3,)") + 1, '9', "needs 36 bytes"},  // shape (9,): the data are too short
      {good.find('}'), ' ', "malformed .npy header"},
      {good.find('\n'), ' ', "does not end with a newline"},
  };
  for (const Case& c : cases) {
    std::string bad = good;
    bad[c.at] = c.byte;
    write_bytes(path("bad.npy"), bad);
    expect_input_error([&] { prt::npy::read(path("bad.npy")); }, path("bad.npy"), c.needle);
  }
}

TEST_F(NpyTest, ReadOfAMissingFileOrDirectory) {
  expect_input_error([&] { prt::npy::read(path("missing.npy")); }, path("missing.npy"),
                     "cannot open");
  expect_input_error([&] { prt::npy::read(dir_.string()); }, dir_.string(), "not a regular file");
}

TEST_F(NpyTest, WritesAtomicallyAndLeavesNothingOnFailure) {
  const std::vector<float> a = {1, 2, 3}, b = {4, 5};
  prt::npy::write_f32(path("x.npy"), a.data(), {3});
  prt::npy::write_f32(path("x.npy"), b.data(), {2});  // replaces
  EXPECT_EQ(files(), std::vector<std::string>{"x.npy"});
  EXPECT_EQ(prt::npy::read(path("x.npy")).f32(), b);

  const std::string missing_dir = path("no/such/dir/y.npy");
  expect_input_error([&] { prt::npy::write_f32(missing_dir, a.data(), {3}); }, missing_dir,
                     "cannot create file");
  // The target is a directory: refused before any temporary is made.
  fs::create_directories(path("taken.npy/inside"));
  expect_input_error([&] { prt::npy::write_f32(path("taken.npy"), a.data(), {3}); },
                     path("taken.npy"), "is a directory, not a regular file");
  std::vector<std::string> names = files();
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"taken.npy", "x.npy"}));
}

}  // namespace

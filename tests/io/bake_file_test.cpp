// Tests for host/io/bake_file.h: .prtb round trips (diffuse grey, exit-radiance RGB with non-square
// matrices, incident, empty), the byte layout docs/file-formats.md documents, every way a file
// can be damaged (truncated at every length, any byte flipped, wrong magic, a future version,
// header values out of range, non-finite or inconsistent payloads, trailing bytes) giving an
// InputError that names the file and the problem, the writer's refusals (NaN, inconsistent
// sizes, a mesh without frames), the streamed writer (blocks in any order from several threads
// give the same file; missing, overlapping and non-finite blocks refused), atomic replacement
// (no temporary left, a good file kept intact on every failure), the mesh checksum's
// definition, export to .npy and the transfer statistics.
// Files are written under $PRT_TEST_TMP (set by ctest) or the system temporary directory.
#include "host/io/bake_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "host/io/atomic_file.h"
#include "host/core/error.h"
#include "host/io/npy.h"
#include "tests/test_bake.h"
#include "tests/test_support.h"

namespace {

namespace fs = std::filesystem;
using prt::BakeFile;
using prt::InputError;
using prt::TransferKind;
// The shared helpers (tests/test_support.h): files, framing, expected exceptions.
using namespace prt::test;  // NOLINT(google-build-using-namespace)

// ---- The layout, as docs/file-formats.md gives it (the tests check the code agrees) ----------

constexpr std::size_t kOffPayloadBytes = 16;  // header section fields, absolute offsets
constexpr std::size_t kOffSeed = 24;
constexpr std::size_t kOffMeshChecksum = 32;
constexpr std::size_t kOffKind = 40;
constexpr std::size_t kOffVertices = 44;
constexpr std::size_t kOffTriangles = 48;
constexpr std::size_t kOffChannels = 52;
constexpr std::size_t kOffLightOrder = 56;
constexpr std::size_t kOffExitOrder = 60;
constexpr std::size_t kOffRows = 64;
constexpr std::size_t kOffCols = 68;
constexpr std::size_t kOffRays = 72;
constexpr std::size_t kOffBounces = 76;
constexpr std::size_t kOffShadows = 80;
constexpr std::size_t kOffUp = 84;      // version 2 on
constexpr std::size_t kOffAlbedo = 88;  // version 3 on
constexpr std::size_t kOffMaterialLength = 92;

// ---- Test data ---------------------------------------------------------------------------------

struct Spec {
  TransferKind kind = TransferKind::Diffuse;
  std::uint32_t channels = 1, light_order = 3, exit_order = 0, vertices = 7, triangles = 5;
};

// A bake with random positions, random orthonormal right-handed frames, random triangles and
// random transfer: every byte differs from its neighbours, so a misplaced array shows.
BakeFile make_bake(const Spec& s, unsigned seed = 1) {
  BakeFile f = random_bake(
      {.kind = s.kind,
       .channels = s.channels,
       .light_order = s.light_order,
       .exit_order = s.exit_order,
       .vertices = s.vertices,
       .triangles = s.triangles,
       .rays = 4096,
       .bounces = 2,
       .shadows = seed % 2 == 1,
       .seed = 0x0123456789abcdefull + seed,
       .options_json = R"({"rays": 4096, "note": "quotes \" and UTF-8 \u00e9 survive"})"},
      seed);
  f.header.up = "xyz"[seed % 3];  // every axis among the seeds
  return f;
}

Spec exit_rgb() {  // 4 x 9 matrices: rows != cols
  Spec s;
  s.kind = TransferKind::Exit;
  s.channels = 3;
  s.light_order = 3;
  s.exit_order = 2;
  return s;
}

// A small file for the exhaustive damage tests (a few hundred bytes).
Spec small() {
  Spec s;
  s.light_order = 2;
  s.vertices = 3;
  s.triangles = 1;
  return s;
}

void expect_same(const BakeFile& a, const BakeFile& b, std::uint32_t version = prt::kBakeVersion) {
  const prt::BakeHeader &x = a.header, &y = b.header;
  EXPECT_EQ(y.version, version);
  EXPECT_EQ(x.kind, y.kind);
  EXPECT_EQ(x.vertices, y.vertices);
  EXPECT_EQ(x.triangles, y.triangles);
  EXPECT_EQ(x.channels, y.channels);
  EXPECT_EQ(x.light_order, y.light_order);
  EXPECT_EQ(x.exit_order, y.exit_order);
  EXPECT_EQ(x.rays, y.rays);
  EXPECT_EQ(x.bounces, y.bounces);
  EXPECT_EQ(x.shadows, y.shadows);
  EXPECT_EQ(x.up, y.up);
  EXPECT_EQ(x.seed, y.seed);
  EXPECT_EQ(x.mesh_checksum, y.mesh_checksum);
  EXPECT_EQ(x.material, y.material);
  EXPECT_EQ(x.projection, y.projection);
  EXPECT_EQ(x.options_json, y.options_json);
  EXPECT_EQ(x.albedo, y.albedo);
  EXPECT_TRUE(same_bits(a.mesh.albedo, b.mesh.albedo));
  EXPECT_TRUE(same_bits(a.mesh.positions, b.mesh.positions));
  EXPECT_TRUE(same_bits(a.mesh.normals, b.mesh.normals));
  EXPECT_TRUE(same_bits(a.mesh.tangents, b.mesh.tangents));
  EXPECT_TRUE(same_bits(a.mesh.bitangents, b.mesh.bitangents));
  EXPECT_TRUE(same_bits(a.mesh.triangles, b.mesh.triangles));
  EXPECT_TRUE(same_bits(a.transfer, b.transfer));
}

class BakeFileTest : public prt::test::DamagedFileTest {
 protected:
  BakeFileTest()
      : DamagedFileTest(
            "bake_file_test", "damaged.prtb", "read_bake",
            [](const std::string& p) { prt::read_bake(p); }, false) {}
  // The bytes of a freshly written small bake.
  std::string small_file_bytes() {
    const std::string p = path("small.prtb");
    prt::write_bake(p, make_bake(small()));
    return read_bytes(p);
  }
};

// ---- Round trips -------------------------------------------------------------------------------

TEST_F(BakeFileTest, RoundTripDiffuseGrey) {
  const BakeFile f = make_bake({});
  EXPECT_EQ(f.header.rows(), 1u);
  EXPECT_EQ(f.header.cols(), 9u);
  prt::write_bake(path("d.prtb"), f);
  expect_same(f, prt::read_bake(path("d.prtb")));
}

TEST_F(BakeFileTest, RoundTripExitRgbNonSquare) {
  const BakeFile f = make_bake(exit_rgb(), 2);
  EXPECT_EQ(f.header.rows(), 4u);
  EXPECT_EQ(f.header.cols(), 9u);
  prt::write_bake(path("e.prtb"), f);
  const BakeFile g = prt::read_bake(path("e.prtb"));
  expect_same(f, g);
  // Layout vertices x channels x rows x cols: vertex 5, channel 2, row 3, col 7.
  const std::size_t at = ((5 * 3 + 2) * 4 + 3) * 9 + 7;
  EXPECT_EQ(g.transfer[at], f.transfer[at]);
  EXPECT_EQ(g.transfer.size(), 7u * 3 * 4 * 9);
}

TEST_F(BakeFileTest, RoundTripIncident) {
  Spec s;
  s.kind = TransferKind::Incident;
  s.channels = 3;
  s.light_order = 4;
  const BakeFile f = make_bake(s, 3);
  EXPECT_EQ(f.header.rows(), 16u);
  EXPECT_EQ(f.header.cols(), 16u);
  prt::write_bake(path("i.prtb"), f);
  expect_same(f, prt::read_bake(path("i.prtb")));
}

TEST_F(BakeFileTest, RoundTripEmptyMeshAndEmptyStrings) {
  Spec s;
  s.vertices = 0;
  s.triangles = 0;
  BakeFile f = make_bake(s);
  f.header.options_json.clear();
  f.mesh.clear_frames();  // an empty mesh has nothing to frame
  prt::write_bake(path("empty.prtb"), f);
  const BakeFile g = prt::read_bake(path("empty.prtb"));
  expect_same(f, g);
  EXPECT_TRUE(g.mesh.positions.empty());
}

// A file whose framing and checksum are right but whose scene fields are absurd (nothing `prt
// bake` writes) is refused on read, naming the field.
TEST_F(BakeFileTest, AbsurdSceneFieldsAreRefusedOnRead) {
  const struct {
    std::function<void(BakeFile&)> change;
    const char* needle;
  } cases[] = {
      {[](BakeFile& f) { f.header.rays = 0; }, "rays is 0"},
      {[](BakeFile& f) { f.header.bounces = 1000000000; }, "bounces is 1000000000"},
      {[](BakeFile& f) { f.header.material = "velvet"; }, "the material 'velvet' does not parse"},
      {[](BakeFile& f) { f.header.material.clear(); }, "the material '' does not parse"},
      {[](BakeFile& f) { f.header.projection = "fancy"; }, "the projection 'fancy'"},
      {[](BakeFile& f) {
         f.mesh.triangles.clear();
         f.header.triangles = 0;
         f.header.mesh_checksum = prt::mesh_checksum(f.mesh);
       },
       "vertices and no triangles"},
  };
  for (const auto& c : cases) {
    BakeFile f = make_bake(small());
    c.change(f);
    prt::write_bake(path("absurd.prtb"), f);
    expect_input_error([&] { prt::read_bake(path("absurd.prtb")); }, path("absurd.prtb"), c.needle);
  }
}

// Each up axis is stored and read back (0 x, 1 y, 2 z at its documented offset).
TEST_F(BakeFileTest, RoundTripEveryUpAxis) {
  BakeFile f = make_bake(small());
  for (const auto& [up, code] : {std::pair{'x', 0u}, std::pair{'y', 1u}, std::pair{'z', 2u}}) {
    f.header.up = up;
    prt::write_bake(path("up.prtb"), f);
    EXPECT_EQ(get_u32(read_bytes(path("up.prtb")), kOffUp), code) << up;
    expect_same(f, prt::read_bake(path("up.prtb")));
  }
}

// A per-vertex albedo (version 3) is stored after the transfer and read back bit for bit.
TEST_F(BakeFileTest, RoundTripWithAlbedo) {
  BakeFile f = make_bake(exit_rgb(), 6);
  for (std::size_t v = 0; v < f.mesh.positions.size(); ++v)
    f.mesh.albedo.emplace_back(0.1f * static_cast<float>(v % 10), 0.5f, 1.0f);
  f.header.albedo = true;
  prt::write_bake(path("a.prtb"), f);
  const std::string b = read_bytes(path("a.prtb"));
  EXPECT_EQ(get_u32(b, kOffAlbedo), 1u);
  EXPECT_EQ(get_u64(b, kOffPayloadBytes),
            48ull * f.header.vertices + 12ull * f.header.triangles + 4ull * f.transfer.size() +
                12ull * f.header.vertices);
  expect_same(f, prt::read_bake(path("a.prtb")));
  // An albedo outside [0, 1] is refused by the writer (nothing written) and the reader.
  f.mesh.albedo[1].y() = 1.5f;
  expect_internal_error([&] { prt::write_bake(path("b.prtb"), f); }, "albedo of vertex 1");
  EXPECT_FALSE(std::filesystem::exists(path("b.prtb")));
  // The flag and the mesh must agree.
  f.mesh.albedo.clear();
  expect_internal_error([&] { prt::write_bake(path("b.prtb"), f); }, "albedo flag");
}

// A read of some parts holds those parts alone, bit for bit what the whole read holds, and
// read_bake_mesh completes a transfer read into the whole file; a file replaced between the
// two reads is refused.
TEST_F(BakeFileTest, PartsReadHoldWhatTheyName) {
  for (const bool albedo : {false, true}) {
    SCOPED_TRACE(albedo ? "with albedo" : "without albedo");
    BakeFile f = make_bake(exit_rgb(), 7);
    if (albedo) {
      for (std::size_t v = 0; v < f.mesh.positions.size(); ++v)
        f.mesh.albedo.emplace_back(0.1f * static_cast<float>(v % 10), 0.5f, 1.0f);
      f.header.albedo = true;
    }
    const std::string p = path("parts.prtb");
    prt::write_bake(p, f);
    const BakeFile whole = prt::read_bake(p);
    BakeFile transfer = prt::read_bake(p, prt::BakeParts::Transfer);
    EXPECT_TRUE(transfer.header == whole.header);
    EXPECT_TRUE(same_bits(transfer.transfer, whole.transfer));
    EXPECT_TRUE(transfer.mesh.positions.empty() && transfer.mesh.normals.empty() &&
                transfer.mesh.tangents.empty() && transfer.mesh.bitangents.empty() &&
                transfer.mesh.triangles.empty() && transfer.mesh.albedo.empty());
    const BakeFile header = prt::read_bake(p, prt::BakeParts::Header);
    EXPECT_TRUE(header.header == whole.header);
    EXPECT_TRUE(header.transfer.empty() && header.mesh.positions.empty() &&
                header.mesh.triangles.empty() && header.mesh.albedo.empty());
    const BakeFile mesh = prt::read_bake(p, prt::BakeParts::Mesh);
    EXPECT_TRUE(mesh.transfer.empty());
    BakeFile mesh_only = whole;
    mesh_only.transfer.clear();
    expect_same(mesh_only, mesh);
    prt::read_bake_mesh(p, transfer);
    expect_same(whole, transfer);

    BakeFile again = prt::read_bake(p, prt::BakeParts::Transfer);
    prt::write_bake(p, make_bake(exit_rgb(), 8));  // another bake at the same path
    expect_input_error([&] { prt::read_bake_mesh(p, again); }, p, "changed while it was read");
    EXPECT_TRUE(again.mesh.positions.empty());
  }
}

// The parts not kept are still read and checksummed: a flipped byte anywhere in the payload is
// corruption whichever part it falls in and whichever parts are kept. The header alone sees no
// payload byte, but still a file cut short.
TEST_F(BakeFileTest, PartsReadSeeEveryPayloadByte) {
  const std::string good = small_file_bytes();
  const std::string p = path("flipped.prtb");
  std::string flipped = good;
  flipped[payload_offset(good)] = static_cast<char>(flipped[payload_offset(good)] ^ 0x10);
  write_bytes(p, flipped);
  EXPECT_NO_THROW(prt::read_bake(p, prt::BakeParts::Header));
  write_bytes(p, good.substr(0, good.size() - 1));
  expect_input_error([&] { prt::read_bake(p, prt::BakeParts::Header); }, p, "truncated");
  for (const prt::BakeParts parts : {prt::BakeParts::Transfer, prt::BakeParts::Mesh})
    for (std::size_t at = payload_offset(good); at < good.size(); ++at) {
      std::string bad = good;
      bad[at] = static_cast<char>(bad[at] ^ 0x10);
      write_bytes(p, bad);
      SCOPED_TRACE("byte " + std::to_string(at));
      expect_input_error([&] { prt::read_bake(p, parts); }, p,
                         "corrupted .prtb file: payload checksum mismatch");
    }
}

// Version 2 and 1 files (the layouts without the albedo field, and without the up field too,
// made here from a version 3 file) still read: without a per-vertex albedo, as up = z for
// version 1, everything else as written.
TEST_F(BakeFileTest, Version1FileReadsAsZUp) {
  for (const Spec& spec : {small(), exit_rgb()}) {
    BakeFile f = make_bake(spec, 4);
    ASSERT_EQ(f.header.up, 'y');
    prt::write_bake(path("v3.prtb"), f);
    const std::string v2 =
        prt::test::without_header_fields(read_bytes(path("v3.prtb")), kOffAlbedo, 4, 3, 2);
    EXPECT_EQ(get_u32(v2, 8), 2u);
    write_bytes(path("v2.prtb"), v2);
    expect_same(f, prt::read_bake(path("v2.prtb")), 2);
    const std::string v1 = version1_of(v2, kOffUp, 3);
    EXPECT_EQ(get_u32(v1, 8), 1u);
    EXPECT_EQ(get_u32(v1, kOffUp), f.header.material.size());  // the material length moved up
    write_bytes(path("v1.prtb"), v1);
    const BakeFile g = prt::read_bake(path("v1.prtb"));
    f.header.up = 'z';
    expect_same(f, g, 1);
  }
}

TEST_F(BakeFileTest, ReplacesAnExistingFile) {
  prt::write_bake(path("x.prtb"), make_bake({}, 1));
  const BakeFile second = make_bake(exit_rgb(), 9);
  prt::write_bake(path("x.prtb"), second);
  expect_same(second, prt::read_bake(path("x.prtb")));
  EXPECT_EQ(files(), std::vector<std::string>{"x.prtb"});
}

// ---- The documented byte layout --------------------------------------------------------------

// The header is padded so that the payload starts at a multiple of 16, whatever the strings.
TEST_F(BakeFileTest, PayloadIsAlignedForEveryStringLength) {
  BakeFile f = make_bake(small());
  for (std::size_t n = 0; n < 40; ++n) {
    f.header.options_json.assign(n, 'o');
    prt::write_bake(path("a.prtb"), f);
    const std::string b = read_bytes(path("a.prtb"));
    EXPECT_EQ(payload_offset(b) % 16, 0u) << n;
    EXPECT_LT(
        kPrefix + header_bytes(b) -
            (kOffMaterialLength + 12 + f.header.material.size() + f.header.projection.size() + n),
        16u)
        << n;
    EXPECT_EQ(prt::read_bake(path("a.prtb")).header.options_json, f.header.options_json);
  }
}

TEST_F(BakeFileTest, LayoutMatchesTheDocumentation) {
  const BakeFile f = make_bake(exit_rgb(), 4);
  prt::write_bake(path("l.prtb"), f);
  const std::string b = read_bytes(path("l.prtb"));
  const prt::BakeHeader& h = f.header;
  EXPECT_EQ(b.substr(0, 8), std::string("PRTBAKE\0", 8));
  EXPECT_EQ(get_u32(b, 8), 3u);
  const std::size_t hb = header_bytes(b);
  const std::uint64_t payload = 48ull * h.vertices + 12ull * h.triangles +
                                4ull * h.vertices * h.channels * h.rows() * h.cols();
  EXPECT_EQ(prt::bake_payload_bytes(h), payload);
  EXPECT_EQ(get_u64(b, kOffPayloadBytes), payload);
  EXPECT_EQ(get_u64(b, kOffSeed), h.seed);
  EXPECT_EQ(get_u64(b, kOffMeshChecksum), h.mesh_checksum);
  EXPECT_EQ(get_u32(b, kOffKind), 1u);
  EXPECT_EQ(get_u32(b, kOffVertices), h.vertices);
  EXPECT_EQ(get_u32(b, kOffTriangles), h.triangles);
  EXPECT_EQ(get_u32(b, kOffChannels), 3u);
  EXPECT_EQ(get_u32(b, kOffLightOrder), 3u);
  EXPECT_EQ(get_u32(b, kOffExitOrder), 2u);
  EXPECT_EQ(get_u32(b, kOffRows), 4u);
  EXPECT_EQ(get_u32(b, kOffCols), 9u);
  EXPECT_EQ(get_u32(b, kOffRays), h.rays);
  EXPECT_EQ(get_u32(b, kOffBounces), h.bounces);
  EXPECT_EQ(get_u32(b, kOffShadows), h.shadows ? 1u : 0u);
  EXPECT_EQ(get_u32(b, kOffUp), 1u);  // make_bake(_, 4) is y-up: 0 x, 1 y, 2 z
  EXPECT_EQ(get_u32(b, kOffAlbedo), 0u);
  // Strings: length, bytes; material, projection, options.
  std::size_t at = kOffMaterialLength;
  for (const std::string* s : {&h.material, &h.projection, &h.options_json}) {
    ASSERT_EQ(get_u32(b, at), s->size());
    EXPECT_EQ(b.substr(at + 4, s->size()), *s);
    at += 4 + s->size();
  }
  // Zero padding to a 16-byte aligned payload, then the header CRC over [0, 16 + H).
  const std::size_t po = payload_offset(b);
  EXPECT_EQ(po % 16, 0u);
  EXPECT_LT(kPrefix + hb - at, 16u);
  for (; at < kPrefix + hb; ++at) EXPECT_EQ(b[at], '\0');
  EXPECT_EQ(get_u32(b, kPrefix + hb), crc(b, 0, kPrefix + hb));
  // Payload: positions, normals, tangents, bitangents, triangles, transfer; then its CRC.
  ASSERT_EQ(b.size(), po + payload + 4);
  std::size_t p = po;
  const auto expect_array = [&](const void* data, std::size_t bytes, const char* name) {
    EXPECT_EQ(std::memcmp(b.data() + p, data, bytes), 0) << name;
    p += bytes;
  };
  const std::size_t vb = 12 * f.mesh.positions.size();
  expect_array(f.mesh.positions.data(), vb, "positions");
  expect_array(f.mesh.normals.data(), vb, "normals");
  expect_array(f.mesh.tangents.data(), vb, "tangents");
  expect_array(f.mesh.bitangents.data(), vb, "bitangents");
  expect_array(f.mesh.triangles.data(), 12 * f.mesh.triangles.size(), "triangles");
  expect_array(f.transfer.data(), 4 * f.transfer.size(), "transfer");
  EXPECT_EQ(get_u32(b, p), crc(b, po, p));
}

// ---- Damaged files -------------------------------------------------------------------------

// Every proper prefix of a valid file is reported as truncated, with the section it ends in.
TEST_F(BakeFileTest, EveryTruncationIsReported) {
  const std::string full = small_file_bytes();
  const std::size_t po = payload_offset(full);
  for (std::size_t n = 0; n < full.size(); ++n) {
    const std::string where = n == 0                ? "empty file"
                              : n < 8               ? "inside the 8-byte magic"
                              : n < kPrefix         ? "inside the 16-byte prefix"
                              : n < po              ? "truncated .prtb file inside the header"
                              : n < full.size() - 4 ? "truncated .prtb file inside the payload:"
                                                    : "inside the payload checksum";
    expect_read_error(full.substr(0, n), {where, "truncated"}, "cut at " + std::to_string(n));
  }
  // The message gives the expected and the actual size.
  expect_read_error(full.substr(0, po + 10), "expected " + std::to_string(full.size()) +
                                                 " bytes, the file has " + std::to_string(po + 10) +
                                                 " bytes");
}

// Any byte of the header section or its checksum changed: a header checksum mismatch.
TEST_F(BakeFileTest, FlippedHeaderByteIsCorrupted) {
  expect_flipped_header_bytes_rejected(small_file_bytes(),
                                       "corrupted .prtb file: header checksum mismatch");
}

// Any byte of the payload or its checksum changed: a payload checksum mismatch.
TEST_F(BakeFileTest, FlippedPayloadByteIsCorrupted) {
  expect_flipped_payload_bytes_rejected(small_file_bytes(),
                                        "corrupted .prtb file: payload checksum mismatch");
}

// The prefix (magic, version, header size) is read before any checksum: each field has its own
// message.
TEST_F(BakeFileTest, DamagedPrefixFields) {
  const std::string good = small_file_bytes();
  std::string bad = good;
  bad[6] = 'X';
  expect_read_error(bad, "not a .prtb bake file");
  expect_read_error("\x89PNG\r\n\x1a\n and more bytes of an image", "not a .prtb bake file");
  expect_read_error("PRTB", "truncated .prtb file: 4 bytes, inside the 8-byte magic");
  bad = good;
  put_u32(bad, 8, 4);
  expect_read_error(bad,
                    "unsupported .prtb version 4 (this build reads versions 1 to 3; written by "
                    "a newer prt?)");
  put_u32(bad, 8, 0);
  expect_read_error(bad, "unsupported .prtb version 0 (this build reads versions 1 to 3)");
  bad = good;
  put_u32(bad, 12, 0xffffff00u);
  expect_read_error(bad, "corrupted .prtb file: header size");
  put_u32(bad, 12, 8);
  expect_read_error(bad, "corrupted .prtb file: header size 8 is impossible");
  put_u32(bad, 12, static_cast<std::uint32_t>(header_bytes(good) + 16));  // aligned, too long
  expect_read_error(bad, "header checksum mismatch");
}

TEST_F(BakeFileTest, TrailingBytesAreRejected) {
  const std::string good = small_file_bytes();
  expect_read_error(good + "x", "1 unexpected bytes after the payload checksum");
}

// Header values out of range, in files whose checksums are right (a buggy or hostile writer).
TEST_F(BakeFileTest, HeaderValuesOutOfRange) {
  const std::string good = small_file_bytes();
  struct Case {
    std::size_t at;
    std::uint32_t value;
    std::string needle;
  };
  const Case cases[] = {
      {kOffLightOrder, 0, "light order 0 is outside [1, 64]"},
      {kOffLightOrder, 65, "light order 65 is outside [1, 64]"},
      {kOffChannels, 2, "channels is 2, not 1 or 3"},
      {kOffChannels, 0, "channels is 0, not 1 or 3"},
      {kOffKind, 7, "unknown transfer kind 7"},
      {kOffExitOrder, 3, "exit order 3 of a diffuse bake must be 0"},
      {kOffKind, 1, "exit order 0 of an exit bake is outside [1, 64]"},
      {kOffRows, 2, "has 1 x 4 matrices, the header says 2 x 4"},
      {kOffCols, 9, "has 1 x 4 matrices, the header says 1 x 9"},
      {kOffShadows, 2, "shadows is 2, not 0 or 1"},
      {kOffUp, 3, "up axis 3 is not 0 (x), 1 (y) or 2 (z)"},
      {kOffUp, 0x7a, "up axis 122 is not 0 (x), 1 (y) or 2 (z)"},  // 'z' as a letter
      {kOffAlbedo, 2, "albedo is 2, not 0 or 1"},
      {kOffAlbedo, 1, "payload size"},
      {kOffVertices, 4, "payload size"},
      {kOffMaterialLength, 0x7fffffff, "more than the 1048576 allowed"},
      {kOffMaterialLength, 1000, "runs past the end of the"},
  };
  for (const Case& c : cases) {
    std::string bad = good;
    put_u32(bad, c.at, c.value);
    reseal_header(bad);
    expect_read_error(bad, {"inconsistent .prtb header: ", c.needle});
  }
  std::string bad = good;
  put_u64(bad, kOffPayloadBytes, get_u64(good, kOffPayloadBytes) + 4);
  reseal_header(bad);
  expect_read_error(bad, "payload size");
  // A nonzero padding byte (the last byte of the header section is padding in this file).
  bad = good;
  const std::size_t last = kPrefix + header_bytes(good) - 1;
  ASSERT_EQ(good[last], '\0');
  bad[last] = 1;
  reseal_header(bad);
  expect_read_error(bad, "nonzero padding byte");
  // The mesh checksum in the header must be that of the stored mesh.
  bad = good;
  put_u64(bad, kOffMeshChecksum, get_u64(good, kOffMeshChecksum) ^ 1);
  reseal_header(bad);
  expect_read_error(bad, "mesh checksum");
}

// Payload values that no valid writer produces, in files whose checksums are right.
TEST_F(BakeFileTest, InvalidPayloadValues) {
  const std::string good = small_file_bytes();
  const std::size_t po = payload_offset(good);
  const std::size_t v = 3, positions = po, normals = po + 12 * v, triangles = po + 48 * v,
                    transfer = triangles + 12;
  const auto with_float = [&](std::size_t at, float value) {
    std::string bad = good;
    put_u32(bad, at, std::bit_cast<std::uint32_t>(value));
    reseal_payload(bad);
    return bad;
  };
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  expect_read_error(with_float(transfer + 4 * 5, nan),
                    "1 of 12 transfer values are NaN or infinite (the first at vertex 1, channel "
                    "0, row 0, col 1)");
  expect_read_error(with_float(transfer, -inf), "transfer values are NaN or infinite");
  expect_read_error(with_float(positions + 4, inf), "the position of vertex 0 is not finite");
  expect_read_error(with_float(normals + 12, nan), "the frame of vertex 1 is not finite");
  expect_read_error(with_float(normals, 2.0f), "is not a right-handed orthonormal frame");
  std::string bad = good;
  put_u32(bad, triangles + 4, 3);
  reseal_payload(bad);
  expect_read_error(bad, "triangle 0 has vertex index 3, not below the 3 vertices");
  // A changed position passes its CRC here, but not the header's mesh checksum.
  expect_read_error(with_float(positions, 0.125f), "mesh checksum");
}

TEST_F(BakeFileTest, MissingFileOrDirectory) {
  expect_input_error([&] { prt::read_bake(path("missing.prtb")); }, path("missing.prtb"),
                     "cannot open");
  expect_input_error([&] { prt::read_bake(dir_.string()); }, dir_.string(), "is a directory");
}

// ---- The writer's refusals ---------------------------------------------------------------------

TEST_F(BakeFileTest, WriteRejectsNonFiniteTransfer) {
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                    -std::numeric_limits<float>::infinity()}) {
    BakeFile f = make_bake(exit_rgb());
    f.transfer[((2 * 3 + 1) * 4 + 3) * 9 + 8] = bad;  // vertex 2, channel 1, row 3, col 8
    expect_input_error([&] { prt::write_bake(path("nan.prtb"), f); }, path("nan.prtb"),
                       "refusing to write a bake file: 1 of 756 transfer values are NaN or "
                       "infinite (the first at vertex 2, channel 1, row 3, col 8)");
  }
  EXPECT_TRUE(files().empty());
}

TEST_F(BakeFileTest, WriteRejectsInconsistentBakeFiles) {
  const std::string p = path("bad.prtb");
  const auto refuse = [&](const std::function<void(BakeFile&)>& edit, const std::string& needle) {
    BakeFile f = make_bake(exit_rgb());
    edit(f);
    expect_internal_error([&] { prt::write_bake(p, f); }, needle);
  };
  refuse([](BakeFile& f) { f.transfer.pop_back(); }, "755 transfer values, the header needs 756");
  refuse([](BakeFile& f) { f.header.vertices = 8; }, "the header says 8 vertices");
  refuse([](BakeFile& f) { f.header.triangles = 4; }, "and 4 triangles, the mesh has 7 and 5");
  refuse([](BakeFile& f) { f.mesh.clear_frames(); }, "no normals, tangents and bitangents");
  refuse([](BakeFile& f) { f.mesh.tangents.pop_back(); }, "no normals, tangents and bitangents");
  refuse([](BakeFile& f) { f.header.channels = 2; }, "invalid header: channels is 2");
  refuse([](BakeFile& f) { f.header.exit_order = 0; }, "exit order 0 of an exit bake");
  refuse([](BakeFile& f) { f.header.light_order = 0; }, "light order 0");
  refuse([](BakeFile& f) { f.header.kind = static_cast<TransferKind>(5); },
         "unknown transfer kind 5");
  refuse([](BakeFile& f) { f.header.mesh_checksum ^= 1; }, "mesh_checksum");
  refuse([](BakeFile& f) { f.header.up = 'Y'; },
         "invalid header: up axis 'Y' (code 89) is not x, y or z");
  refuse([](BakeFile& f) { f.header.up = '\0'; }, "invalid header: up axis (code 0) is not x");
  refuse([](BakeFile& f) { f.header.material = std::string("a\0b", 3); },
         "material contains a NUL");
  refuse([](BakeFile& f) { f.header.options_json.assign(prt::kMaxBakeStringBytes + 1, 'x'); },
         "options is 1048577 bytes");
  refuse([](BakeFile& f) { f.mesh.normals[3] *= 2.0f; },
         "frame (tangent, bitangent, normal) of vertex 3");
  refuse([](BakeFile& f) { std::swap(f.mesh.tangents[1], f.mesh.bitangents[1]); },
         "not a right-handed orthonormal frame");  // left-handed
  refuse(
      [](BakeFile& f) {
        f.mesh.triangles[2][1] = 7;
        f.header.mesh_checksum = prt::mesh_checksum(f.mesh);
      },
      "triangle 2 has vertex index 7");
  EXPECT_TRUE(files().empty());
}

// ---- The streamed writer ------------------------------------------------------------------------

// A bake with a per-vertex albedo and enough vertices for many blocks.
BakeFile albedo_bake() {
  Spec spec = exit_rgb();
  spec.vertices = 61;
  spec.triangles = 40;
  BakeFile f = make_bake(spec, 5);
  for (std::size_t v = 0; v < f.mesh.positions.size(); ++v)
    f.mesh.albedo.emplace_back(0.01f * static_cast<float>(v), 0.5f, 1.0f);
  f.header.albedo = true;
  return f;
}

// Blocks of 1 to 7 vertices covering the mesh, in a shuffled order.
std::vector<std::pair<std::size_t, std::size_t>> shuffled_blocks(std::size_t vertices,
                                                                 unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<std::pair<std::size_t, std::size_t>> blocks;
  for (std::size_t v = 0; v < vertices;) {
    const std::size_t n = std::min<std::size_t>(vertices - v, 1 + rng() % 7);
    blocks.emplace_back(v, n);
    v += n;
  }
  std::shuffle(blocks.begin(), blocks.end(), rng);
  return blocks;
}

// The transfer put block by block, in any order and from several threads, gives write_bake's
// file byte for byte (its payload checksum combined from the blocks'), for each kind.
TEST_F(BakeFileTest, StreamedBlocksInAnyOrderGiveWriteBakesFile) {
  Spec incident;
  incident.kind = TransferKind::Incident;
  incident.vertices = 33;
  incident.triangles = 20;
  Spec diffuse;
  diffuse.vertices = 50;
  diffuse.triangles = 31;
  for (const BakeFile& f : {albedo_bake(), make_bake(incident, 7), make_bake(diffuse, 8)}) {
    prt::write_bake(path("whole.prtb"), f);
    fs::remove(path("streamed.prtb"));  // the previous kind's
    const std::size_t width = f.transfer.size() / f.header.vertices;
    const auto blocks = shuffled_blocks(f.header.vertices, f.header.vertices);
    {
      prt::BakeStreamWriter out(path("streamed.prtb"), f);
      constexpr std::size_t kThreads = 3;
      std::vector<std::thread> threads;
      for (std::size_t t = 0; t < kThreads; ++t)
        threads.emplace_back([&, t] {
          for (std::size_t i = t; i < blocks.size(); i += kThreads)
            out.put(blocks[i].first, blocks[i].second, f.transfer.data() + blocks[i].first * width);
        });
      for (std::thread& t : threads) t.join();
      EXPECT_FALSE(fs::exists(path("streamed.prtb")));  // nothing there before commit
      out.commit();
    }
    EXPECT_EQ(read_bytes(path("streamed.prtb")), read_bytes(path("whole.prtb")));
  }
  EXPECT_EQ(files(), (std::vector<std::string>{"streamed.prtb", "whole.prtb"}));
}

// Blocks that miss or overlap vertices, or lie outside the mesh, are refused (InternalError),
// a non-finite value is named by its vertex, channel, row and column in the file, and a writer
// dropped before commit: in every case nothing is left.
TEST_F(BakeFileTest, StreamedWriterRefusalsLeaveNothing) {
  const BakeFile f = albedo_bake();
  const std::size_t width = f.transfer.size() / f.header.vertices;
  const float* t = f.transfer.data();
  const std::string p = path("s.prtb");
  {
    prt::BakeStreamWriter out(p, f);
    out.put(0, 30, t);
    out.put(31, 30, t + 31 * width);
    expect_internal_error([&] { out.commit(); }, "blocks miss vertex 30");
  }
  {
    prt::BakeStreamWriter out(p, f);
    out.put(0, 31, t);
    out.put(30, 31, t + 30 * width);
    expect_internal_error([&] { out.commit(); }, "blocks overlap at vertex 30");
  }
  {
    prt::BakeStreamWriter out(p, f);
    out.put(0, 60, t);
    expect_internal_error([&] { out.commit(); }, "blocks end at vertex 60 of 61");
    expect_internal_error([&] { out.put(60, 2, t); }, "vertices [60, 62) outside the mesh's 61");
  }
  {
    std::vector<float> block(t + 2 * width, t + 5 * width);                // vertices 2, 3, 4
    block[(1 * 4 + 3) * 9 + 8] = std::numeric_limits<float>::quiet_NaN();  // vertex 2, channel 1
    prt::BakeStreamWriter out(p, f);
    expect_input_error([&] { out.put(2, 3, block.data()); }, p,
                       "refusing to write a bake file: 1 of " + std::to_string(3 * width) +
                           " transfer values are NaN or infinite (the first at vertex 2, "
                           "channel 1, row 3, col 8)");
  }
  {
    prt::BakeStreamWriter out(p, f);
    out.put(0, f.header.vertices, t);
  }  // dropped before commit
  EXPECT_TRUE(files().empty());
}

// ---- Atomic replacement ------------------------------------------------------------------------

// A failed write (refused, or failing half way) leaves an existing good file byte for byte.
TEST_F(BakeFileTest, FailedWriteKeepsTheExistingFile) {
  const std::string p = path("good.prtb");
  prt::write_bake(p, make_bake({}));
  const std::string before = read_bytes(p);

  BakeFile nan = make_bake(exit_rgb());
  nan.transfer[0] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(prt::write_bake(p, nan), InputError);
  EXPECT_EQ(read_bytes(p), before);

  // The write itself fails part way: a file size limit below the new file's size makes write(2)
  // fail with EFBIG once the temporary file reaches it (SIGXFSZ ignored so that the process
  // survives); the temporary must be removed and the old file kept.
  const BakeFile big = make_bake(exit_rgb());
  ASSERT_NO_FATAL_FAILURE(expect_cut_write_keeps_target(
      p, before, [&] { prt::write_bake(p, big); }));  // the file is about 3.5 KB
  expect_same(make_bake({}), prt::read_bake(p));
}

// A directory without write permission, a parent that is a file, a missing parent, and a
// non-empty directory in the way of the rename: each refused, nothing left behind.
TEST_F(BakeFileTest, UnwritableDirectoryLeavesNothing) {
  const BakeFile f = make_bake({});
  expect_unwritable_targets_leave_nothing("prtb",
                                          [&](const std::string& p) { prt::write_bake(p, f); });
}

// Dropped without commit (an exception between creation and commit): the destructor removes
// the temporary and leaves the target as it was.
TEST_F(BakeFileTest, AtomicFileWithoutCommitLeavesNothing) {
  write_bytes(path("t.bin"), "old");
  {
    prt::AtomicFile file(path("t.bin"));
    file.write("new bytes", 9);
    EXPECT_TRUE(fs::exists(file.temp_path()));
    EXPECT_EQ(fs::path(file.temp_path()).parent_path(), dir_);
    EXPECT_EQ(fs::path(file.temp_path()).filename().string().rfind(".t.bin.tmp.", 0), 0u);
  }
  EXPECT_EQ(files(), std::vector<std::string>{"t.bin"});
  EXPECT_EQ(read_bytes(path("t.bin")), "old");
  {
    prt::AtomicFile file(path("t.bin"));
    file.write("new bytes", 9);
    file.commit();
  }
  EXPECT_EQ(files(), std::vector<std::string>{"t.bin"});
  EXPECT_EQ(read_bytes(path("t.bin")), "new bytes");
}

// ---- Mesh checksum -----------------------------------------------------------------------------

// Golden values from an independent implementation (Python: FNV-1a 64 over
// struct.pack('<QQ', V, T) + struct.pack('<12f', positions) + struct.pack('<6I', indices)).
// A change here changes every stored checksum: it needs a new file format version.
TEST(MeshChecksum, MatchesTheDocumentedDefinition) {
  prt::Mesh m;
  EXPECT_EQ(prt::mesh_checksum(m), 0x88201fb960ff6465ull);  // 16 zero bytes
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-1.5f, 0.25f, 3}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  EXPECT_EQ(prt::mesh_checksum(m), 0x9bee32773a306a52ull);
}

TEST(MeshChecksum, SeesEveryBitOfPositionsAndIndicesButNotFrames) {
  const BakeFile f = make_bake({});
  const std::uint64_t base = prt::mesh_checksum(f.mesh);
  for (std::size_t v = 0; v < f.mesh.positions.size(); ++v)
    for (int axis = 0; axis < 3; ++axis) {
      prt::Mesh m = f.mesh;
      m.positions[v][axis] = std::nextafter(m.positions[v][axis], 100.0f);  // one ulp
      EXPECT_NE(prt::mesh_checksum(m), base) << v << " " << axis;
    }
  prt::Mesh m = f.mesh;
  m.positions[0].x() = 0.0f;
  const std::uint64_t plus_zero = prt::mesh_checksum(m);
  m.positions[0].x() = -0.0f;
  EXPECT_NE(prt::mesh_checksum(m), plus_zero);  // bit patterns, not values
  m = f.mesh;
  std::swap(m.triangles[0][0], m.triangles[0][1]);
  if (m.triangles[0][0] != m.triangles[0][1]) {
    EXPECT_NE(prt::mesh_checksum(m), base);
  }
  m = f.mesh;
  m.triangles.pop_back();
  EXPECT_NE(prt::mesh_checksum(m), base);
  m = f.mesh;
  m.normals[0] = -m.normals[0];
  m.clear_frames();
  EXPECT_EQ(prt::mesh_checksum(m), base);
}

// ---- Export and statistics ---------------------------------------------------------------------

// A full disk part way through an export (a file size limit that the transfer array, the last
// and largest, passes) leaves the directory as it was: no array of the new set, no staging.
TEST_F(BakeFileTest, ExportNpyIsAllOrNothing) {
  const BakeFile f = make_bake(exit_rgb(), 5);
  fs::create_directories(path("npy"));
  write_bytes(path("npy/positions.npy"), "old positions");
  std::size_t largest_small = 0;  // every array but the transfer fits under the limit
  {
    const std::vector<prt::NpyExport> probe = prt::export_npy(f, path("probe"));
    for (const prt::NpyExport& e : probe)
      if (fs::path(e.path).filename() != "transfer.npy")
        largest_small = std::max<std::size_t>(largest_small, fs::file_size(e.path));
    ASSERT_GT(fs::file_size(path("probe/transfer.npy")), largest_small + 64);
  }
  bool threw = false;
  std::string message;
  ASSERT_NO_FATAL_FAILURE(prt::test::run_under_file_size_limit(
      largest_small + 64, [&] { prt::export_npy(f, path("npy")); }, &threw, &message));
  EXPECT_TRUE(threw);
  EXPECT_NE(message.find(path("npy/transfer.npy") + ": cannot write"), std::string::npos)
      << message;
  EXPECT_EQ(files(dir_ / "npy"), std::vector<std::string>{"positions.npy"});
  EXPECT_EQ(read_bytes(path("npy/positions.npy")), "old positions");
}

TEST_F(BakeFileTest, ExportNpyWritesEveryArray) {
  const BakeFile f = make_bake(exit_rgb(), 5);
  const std::string out = path("npy/sub");  // created, parents included
  const std::vector<prt::NpyExport> written = prt::export_npy(f, out);
  const std::vector<std::string> names = {"positions.npy",  "normals.npy", "tangents.npy",
                                          "bitangents.npy", "indices.npy", "transfer.npy"};
  ASSERT_EQ(written.size(), names.size());
  const void* data[] = {f.mesh.positions.data(),  f.mesh.normals.data(),   f.mesh.tangents.data(),
                        f.mesh.bitangents.data(), f.mesh.triangles.data(), f.transfer.data()};
  for (std::size_t i = 0; i < names.size(); ++i) {
    SCOPED_TRACE(names[i]);
    EXPECT_EQ(written[i].path, (fs::path(out) / names[i]).string());
    const prt::npy::Array a = prt::npy::read(written[i].path);
    EXPECT_EQ(a.dtype, i == 4 ? "<u4" : "<f4");
    EXPECT_EQ(a.dtype, written[i].dtype);
    EXPECT_EQ(a.shape, written[i].shape);
    const std::vector<std::size_t> expected_shape =
        i == 5 ? std::vector<std::size_t>{7, 3, 4, 9}
               : std::vector<std::size_t>{i == 4 ? std::size_t{5} : std::size_t{7}, 3};
    EXPECT_EQ(a.shape, expected_shape);
    EXPECT_EQ(std::memcmp(a.bytes.data(), data[i], a.bytes.size()), 0);
  }
  std::vector<std::string> sorted = names;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(files(out), sorted);  // and no temporary files

  write_bytes(path("file"), "x");
  expect_input_error([&] { prt::export_npy(f, path("file")); }, path("file"),
                     "cannot create directory");
  BakeFile no_frames = f;
  no_frames.mesh.clear_frames();
  expect_internal_error([&] { prt::export_npy(no_frames, out); }, "no normals");
}

TEST(TransferStats, HandComputedExample) {
  // Three vertices, grey, diffuse order 2 (four coefficients). Vertex 2 has coefficient 0 equal
  // to zero but is not a zero vector.
  BakeFile f;
  f.header.kind = TransferKind::Diffuse;
  f.header.vertices = 3;
  f.header.channels = 1;
  f.header.light_order = 2;
  f.transfer = {1, -2, 3, 0, /**/ 0, 0, 0, 0, /**/ 0, 0, 0, 4};
  const prt::TransferStats s = prt::transfer_stats(f);
  EXPECT_EQ(s.values, 12u);
  EXPECT_EQ(s.min, -2);
  EXPECT_EQ(s.max, 4);
  EXPECT_DOUBLE_EQ(s.mean, 6.0 / 12);
  EXPECT_DOUBLE_EQ(s.rms, std::sqrt(30.0 / 12));
  ASSERT_EQ(s.coeff0_mean.size(), 1u);
  EXPECT_DOUBLE_EQ(s.coeff0_mean[0], 1.0 / 3);
  EXPECT_EQ(s.zero_vertices, 1u);

  // RGB, order 1: one mean per channel; a vertex is a zero vector only if every channel is.
  BakeFile rgb;
  rgb.header.vertices = 3;
  rgb.header.channels = 3;
  rgb.header.light_order = 1;
  rgb.transfer = {1, -2, 3, /**/ 0, 0, 0, /**/ 0, 0, 5};
  const prt::TransferStats rs = prt::transfer_stats(rgb);
  EXPECT_EQ(rs.coeff0_mean, (std::vector<double>{1.0 / 3, -2.0 / 3, 8.0 / 3}));
  EXPECT_EQ(rs.zero_vertices, 1u);

  // Matrices: coefficient 0 is element (0, 0) of each channel's matrix.
  BakeFile g = make_bake(exit_rgb(), 6);
  const prt::TransferStats t = prt::transfer_stats(g);
  for (std::size_t c = 0; c < 3; ++c) {
    double sum = 0;
    for (std::size_t v = 0; v < 7; ++v) sum += g.transfer[(v * 3 + c) * 36];
    EXPECT_NEAR(t.coeff0_mean[c], sum / 7, 1e-12);
  }
  EXPECT_EQ(t.zero_vertices, 0u);
  EXPECT_EQ(*std::min_element(g.transfer.begin(), g.transfer.end()), t.min);

  BakeFile empty;
  empty.header.light_order = 2;
  const prt::TransferStats e = prt::transfer_stats(empty);
  EXPECT_EQ(e.values, 0u);
  EXPECT_EQ(e.coeff0_mean, std::vector<double>{0});
  g.transfer.pop_back();
  EXPECT_THROW(prt::transfer_stats(g), prt::InternalError);
}

TEST(TransferKindNames, RoundTripAndUnknown) {
  for (TransferKind k : {TransferKind::Diffuse, TransferKind::Exit, TransferKind::Incident})
    EXPECT_EQ(prt::parse_transfer_kind(prt::to_string(k)), k);
  expect_input_error([] { prt::parse_transfer_kind("glossy"); }, "glossy",
                     "unknown transfer kind (one of diffuse, exit, incident)");
}

}  // namespace

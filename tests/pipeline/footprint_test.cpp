// The footprint before a long job: the output sizes it predicts against the files the bake and
// the compression really write, the peak's growth with bounces and channels, and the refusals
// naming the output (disk) or --memory-limit (memory) with both figures.
#include "host/pipeline/footprint.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "host/core/brdf.h"
#include "host/core/error.h"
#include "host/cpca/cpca.h"
#include "host/io/cpca_file.h"
#include "host/io/system_resources.h"
#include "host/mesh/mesh_gen.h"
#include "tests/test_support.h"

namespace {

using prt::BakeOptions;
using prt::Footprint;

// The predicted output may exceed the file by the header allowance, never fall short of it.
constexpr std::uint64_t kHeaderSlack = 64 << 10;

class FootprintTest : public prt::test::TempDirTest {
 protected:
  FootprintTest() : TempDirTest("footprint") {}
};

BakeOptions options(prt::TransferKind kind, int order, int bounces, float green = 0.5f) {
  BakeOptions o;
  o.kind = kind;
  o.order = order;
  o.rays = 16;
  o.bounces = bounces;
  if (kind != prt::TransferKind::Diffuse)
    o.material = prt::parse_material("phong:8", Eigen::Vector3f::Ones());
  o.material.albedo = {0.5f, green, 0.5f};
  return o;
}

TEST_F(FootprintTest, OutputBytesCoverTheWrittenBakeAndCompression) {
  const prt::Mesh plain = prt::make_sphere(2);
  prt::Mesh coloured = plain;  // a per-vertex albedo, stored in both files
  coloured.albedo.assign(plain.positions.size(), Eigen::Vector3f(0.3f, 0.6f, 0.9f));
  BakeOptions unit = options(prt::TransferKind::Diffuse, 4, 1);
  unit.material.albedo.setOnes();
  const std::pair<const prt::Mesh*, BakeOptions> cases[] = {
      {&plain, options(prt::TransferKind::Diffuse, 4, 1)},
      {&plain, options(prt::TransferKind::Diffuse, 3, 1, 0.9f)},
      {&plain, options(prt::TransferKind::Exit, 3, 0)},
      {&coloured, unit}};
  for (const auto& [mesh_ptr, o] : cases) {
    const prt::Mesh& mesh = *mesh_ptr;
    const prt::BakeFile baked = prt::bake(mesh, o);
    EXPECT_EQ(baked.header.channels, static_cast<std::uint32_t>(prt::bake_channels(o, mesh)));
    const std::string prtb = path("b.prtb");
    prt::write_bake(prtb, baked);
    const std::uint64_t prtb_bytes = std::filesystem::file_size(prtb);
    for (bool streamed : {false, true}) {
      const Footprint f = prt::bake_footprint(mesh, o, streamed);
      EXPECT_GE(f.output_bytes, prtb_bytes);
      EXPECT_LE(f.output_bytes, prtb_bytes + kHeaderSlack);
      // Held whole, the transfer is in the peak; streamed, at least the mesh is.
      const std::uint64_t transfer = sizeof(float) * baked.transfer.size();
      EXPECT_GT(f.peak_bytes,
                prt::kBakeFixedBytes + f.output_bytes - kHeaderSlack - (streamed ? transfer : 0));
    }

    prt::cpca::Options co;
    co.clusters = 8;
    co.pca = 3;
    prt::cpca::Stats stats;
    const prt::cpca::Model model = prt::compress_bake(baked, co, &stats);
    const std::uint64_t input_transfer = sizeof(float) * baked.transfer.size();
    for (bool keep : {false, true}) {
      const std::string cpca = path("c.cpca");
      prt::write_cpca(cpca, prt::make_cpca_file(baked, model, stats, co, keep));
      const Footprint c = prt::compress_footprint(baked.header, co, keep);
      EXPECT_GE(c.output_bytes, std::filesystem::file_size(cpca)) << keep;
      EXPECT_LE(c.output_bytes, std::filesystem::file_size(cpca) + kHeaderSlack) << keep;
      // The input's transfer is held with everything the output holds (the reference, when
      // kept, is that transfer).
      EXPECT_GT(c.peak_bytes, prt::kCompressFixedBytes + c.output_bytes - kHeaderSlack +
                                  (keep ? 0 : input_transfer));
    }
  }
}

TEST(Footprint, PeakGrowsWithTheArraysBouncesHold) {
  prt::Mesh mesh;
  mesh.positions.resize(100000);
  mesh.triangles.resize(200000);
  const std::uint64_t V = mesh.positions.size();
  const auto peak = [&](int bounces, bool streamed) {
    return prt::bake_footprint(mesh, options(prt::TransferKind::Exit, 5, bounces), streamed)
        .peak_bytes;
  };
  const std::uint64_t transfer = V * sizeof(float) * 25 * 25;  // one grey channel, 25 x 25
  const std::uint64_t rotations = prt::kGlossyBounceBytesPerVertex * V;
  // Held whole: one array without bounces, two with one or two bounces, three with more
  // (bake.h, memory).
  EXPECT_EQ(peak(1, false) - peak(0, false), transfer + rotations);
  EXPECT_EQ(peak(2, false), peak(1, false));
  EXPECT_EQ(peak(3, false) - peak(2, false), transfer);
  // Streamed: none without bounces, then one array more per bounce up to three.
  EXPECT_EQ(peak(0, false) - peak(0, true), transfer);
  EXPECT_EQ(peak(1, false) - peak(1, true), transfer);
  EXPECT_EQ(peak(2, true) - peak(1, true), transfer);
  EXPECT_EQ(peak(3, true), peak(3, false));
  EXPECT_EQ(peak(4, true), peak(3, true));
}

TEST(Footprint, RefusalsNameTheOutputOrTheOptionWithBothFigures) {
  const Footprint f{std::uint64_t{3} << 30, std::uint64_t{5} << 30};
  try {
    prt::check_footprint(f, "the bake", "/data/out.prtb", std::uint64_t{1} << 30, std::nullopt,
                         "memory-limit", "MemAvailable");
    FAIL() << "a full disk was not refused";
  } catch (const prt::InputError& e) {
    EXPECT_EQ(e.subject(), "/data/out.prtb");
    prt::test::expect_contains_all(e.what(), {"3.0 GiB", "1.0 GiB free"});
  }
  try {
    prt::check_footprint(f, "the bake", "/data/out.prtb", std::nullopt, std::uint64_t{4} << 30,
                         "memory-limit", "--memory-limit");
    FAIL() << "too little memory was not refused";
  } catch (const prt::InputError& e) {
    EXPECT_TRUE(e.is_value());
    prt::test::expect_contains_all(e.what(), {"memory-limit", "5.0 GiB", "4.0 GiB"});
  }
  // Enough of both, or figures the system did not give: no refusal.
  EXPECT_NO_THROW(prt::check_footprint(f, "the bake", "x", f.output_bytes, f.peak_bytes,
                                       "memory-limit", "MemAvailable"));
  EXPECT_NO_THROW(
      prt::check_footprint(f, "the bake", "x", std::nullopt, std::nullopt, "m", "MemAvailable"));
}

TEST(Footprint, ByteSizeText) {
  EXPECT_EQ(prt::byte_size_text(512), "512 bytes");
  EXPECT_EQ(prt::byte_size_text(1536), "1.5 KiB");
  EXPECT_EQ(prt::byte_size_text(std::uint64_t{230} << 20), "230 MiB");
  EXPECT_EQ(prt::byte_size_text(std::uint64_t{3} << 40), "3.0 TiB");
}

TEST(SystemResources, ReportsThisMachine) {
  const auto memory = prt::available_memory_bytes();
  ASSERT_TRUE(memory.has_value());
  EXPECT_GT(*memory, std::uint64_t{16} << 20);
  const auto disk = prt::available_disk_bytes(prt::test::temp_root().string() + "/x.prtb");
  ASSERT_TRUE(disk.has_value());
  EXPECT_GT(*disk, 0u);
  EXPECT_FALSE(prt::available_disk_bytes("/no/such/dir/x.prtb").has_value());
  // 64 MiB touched page by page is resident now and counted in the peak (the kernel updates
  // ru_maxrss lazily, so the peak is compared with what was touched, not with the current RSS).
  constexpr std::size_t kTouched = std::size_t{64} << 20;
  std::vector<char> block(kTouched, 1);
  EXPECT_GE(prt::current_rss_bytes(), kTouched);
  EXPECT_GE(prt::peak_rss_bytes(), kTouched);
  EXPECT_EQ(block[kTouched / 2], 1);
}

}  // namespace

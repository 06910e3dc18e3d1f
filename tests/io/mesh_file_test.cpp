// save_mesh: the encoded mesh written atomically, so a failed write keeps the old file whole and
// leaves no partial one, and non-regular targets are refused.
#include "host/io/mesh_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <string>

#include "host/mesh/mesh_gen.h"
#include "host/mesh/mesh_io.h"
#include "tests/test_support.h"

namespace {

class MeshFileTest : public prt::test::TempDirTest {
 protected:
  MeshFileTest() : TempDirTest("mesh_file_test") {}
};

TEST_F(MeshFileTest, WritesWhatEncodeMeshEncodesAndReadsBack) {
  const prt::Mesh m = prt::make_mesh("torus");
  for (const char* name : {"t.obj", "t.ply", "t.off", "t.stl"}) {
    prt::save_mesh(path(name), m);
    EXPECT_EQ(prt::test::read_bytes(path(name)), prt::encode_mesh(path(name), m)) << name;
    EXPECT_EQ(prt::load_mesh(path(name)).mesh.triangles.size(), m.triangles.size()) << name;
  }
}

TEST_F(MeshFileTest, TextFormatsRoundTripEveryFloatExactly) {
  // 9 significant digits at every magnitude (not 9 decimals, which lose small coordinates).
  prt::Mesh m;
  const float third = 1.0f / 3.0f;  // no short decimal: every digit counts
  m.positions = {{third * 1e-4f, third * 1e-2f, third * 1e4f},
                 {-third * 1e-6f, 1.0f, 0.1f},
                 {third, -third * 1e5f, 0}};
  m.triangles = {{0, 1, 2}};
  for (const char* name : {"tiny.obj", "tiny.off"}) {
    prt::save_mesh(path(name), m);
    const prt::Mesh back = prt::load_mesh(path(name)).mesh;
    ASSERT_EQ(back.positions.size(), 3u) << name;
    for (std::size_t v = 0; v < 3; ++v)
      for (int c = 0; c < 3; ++c) EXPECT_EQ(back.positions[v][c], m.positions[v][c]) << name;
  }
}

TEST_F(MeshFileTest, AFullDiskKeepsTheOldFileAndLeavesNoPart) {
  // A file size limit stands in for a full disk: the write fails part way.
  prt::test::write_bytes(path("t.obj"), "old");
  expect_cut_write_keeps_target(path("t.obj"), "old",
                                [&] { prt::save_mesh(path("t.obj"), prt::make_mesh("torus")); });
}

TEST_F(MeshFileTest, UnwritableTargetsLeaveNothing) {
  expect_unwritable_targets_leave_nothing(
      "obj", [](const std::string& p) { prt::save_mesh(p, prt::make_mesh("torus")); });
}

TEST_F(MeshFileTest, AFifoTargetIsRefusedAndKept) {
  ASSERT_EQ(::mkfifo(path("pipe.obj").c_str(), 0600), 0);
  prt::test::expect_input_error([&] { prt::save_mesh(path("pipe.obj"), prt::make_mesh("torus")); },
                                path("pipe.obj"), "is a FIFO");
  EXPECT_TRUE(std::filesystem::is_fifo(path("pipe.obj")));
}

}  // namespace

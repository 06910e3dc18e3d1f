// Mesh files: every bad-input case the readers are known to hide (host/mesh/mesh_io.h) in each
// format, written by the test itself, plus round trips and the atomic write.
#include "host/mesh/mesh_io.h"

#include "host/io/mesh_file.h"

#include "host/core/error.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"

#include <OpenMesh/Core/System/omstream.hh>

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

namespace prt {
namespace {

namespace fs = std::filesystem;

// A fresh directory per test, under PRT_TEST_TMP when ctest sets it.
fs::path test_dir() {
  const char* root = std::getenv("PRT_TEST_TMP");
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const fs::path dir = fs::path(root ? root : fs::temp_directory_path().string()) / "mesh_io_test" /
                       (std::string(info->test_suite_name()) + "." + info->name());
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string write_file(const fs::path& dir, const std::string& name, const std::string& bytes) {
  const fs::path p = dir / name;
  std::ofstream(p, std::ios::binary) << bytes;
  return p.string();
}

// --- binary builders ----------------------------------------------------------------------

template <class T>
void put(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}

using Tri = std::array<Eigen::Vector3f, 3>;

const Eigen::Vector3f kTet[4] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
const int kTetFaces[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};

std::vector<Tri> tet_triangles() {
  std::vector<Tri> t;
  for (const auto& f : kTetFaces) t.push_back({kTet[f[0]], kTet[f[1]], kTet[f[2]]});
  return t;
}

// Binary STL (little endian, this machine's order); `declared` overrides the triangle count.
std::string binary_stl(const std::vector<Tri>& tris, std::int64_t declared = -1,
                       const std::string& header = "binary stl written by mesh_io_test") {
  std::string out = header;
  out.resize(80, ' ');
  put<std::uint32_t>(out, static_cast<std::uint32_t>(
                              declared < 0 ? static_cast<std::int64_t>(tris.size()) : declared));
  for (const Tri& t : tris) {
    for (int k = 0; k < 3; ++k) put<float>(out, 0.0f);  // normal: readers recompute
    for (const auto& p : t)
      for (int k = 0; k < 3; ++k) put<float>(out, p[k]);
    put<std::uint16_t>(out, 0);
  }
  return out;
}

std::string ascii_stl(const std::vector<Tri>& tris, bool end = true) {
  std::ostringstream s;
  s << "solid test\n";
  for (const Tri& t : tris) {
    s << "  facet normal 0 0 0\n    outer loop\n";
    for (const auto& p : t) s << "      vertex " << p.x() << " " << p.y() << " " << p.z() << "\n";
    s << "    endloop\n  endfacet\n";
  }
  if (end) s << "endsolid test\n";
  return s.str();
}

std::string ply_header(const std::string& format, std::size_t nv, std::size_t nf) {
  return "ply\nformat " + format + " 1.0\ncomment by mesh_io_test\nelement vertex " +
         std::to_string(nv) +
         "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
         std::to_string(nf) + "\nproperty list uchar int vertex_indices\nend_header\n";
}

std::string binary_ply(const std::vector<Eigen::Vector3f>& v,
                       const std::vector<std::vector<int>>& f) {
  std::string out = ply_header("binary_little_endian", v.size(), f.size());
  for (const auto& p : v)
    for (int k = 0; k < 3; ++k) put<float>(out, p[k]);
  for (const auto& face : f) {
    put<std::uint8_t>(out, static_cast<std::uint8_t>(face.size()));
    for (int i : face) put<std::int32_t>(out, i);
  }
  return out;
}

const char* const kTetObj =
    "# tetrahedron\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
const char* const kTetOff =
    "OFF\n4 4 6\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
const std::string kTetPlyBody = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

// The InputError of load_mesh, checked to name the file.
InputError load_error(const std::string& path) {
  try {
    load_mesh(path);
  } catch (const InputError& e) {
    EXPECT_EQ(e.subject(), path);
    EXPECT_EQ(std::string(e.what()).rfind(path + ": ", 0), 0u) << e.what();
    return e;
  }
  ADD_FAILURE() << "load_mesh(" << path << ") did not throw";
  return InputError(path, "");
}

std::size_t count_of(const ValidationReport& r, const char* code) {
  const ValidationIssue* issue = r.find(code);
  return issue ? issue->count : 0;
}

void expect_clean_tetrahedron(const std::string& path) {
  SCOPED_TRACE(path);
  const LoadedMesh m = load_mesh(path);
  EXPECT_TRUE(m.report.issues.empty()) << m.report.summary();
  EXPECT_EQ(m.report.vertices, 4u);
  EXPECT_EQ(m.report.faces, 4u);
  EXPECT_EQ(m.mesh.positions.size(), 4u);
  EXPECT_EQ(m.mesh.triangles.size(), 4u);
  EXPECT_TRUE(m.report.closed);
  EXPECT_NEAR(m.report.signed_volume, 1.0 / 6.0, 1e-7);
}

// --- every format reads a clean file --------------------------------------------------------

TEST(MeshIo, ReadsEachFormat) {
  const fs::path dir = test_dir();
  expect_clean_tetrahedron(write_file(dir, "tet.obj", kTetObj));
  expect_clean_tetrahedron(write_file(dir, "tet.off", kTetOff));
  expect_clean_tetrahedron(
      write_file(dir, "tet_ascii.ply", ply_header("ascii", 4, 4) + kTetPlyBody));
  expect_clean_tetrahedron(write_file(dir, "tet_binary.ply",
                                      binary_ply({kTet[0], kTet[1], kTet[2], kTet[3]},
                                                 {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}})));
  expect_clean_tetrahedron(write_file(dir, "tet_ascii.stl", ascii_stl(tet_triangles())));
  expect_clean_tetrahedron(write_file(dir, "tet_binary.stl", binary_stl(tet_triangles())));
  // A binary STL whose 80-byte comment starts with "solid" (some exporters do this) is still
  // binary: its size matches its triangle count.
  expect_clean_tetrahedron(
      write_file(dir, "tet_solid_header.stl", binary_stl(tet_triangles(), -1, "solid but binary")));
  // Extensions are case-insensitive.
  expect_clean_tetrahedron(write_file(dir, "TET.OBJ", kTetObj));
}

TEST(MeshIo, ObjPolygonsRelativeIndicesAndAttributes) {
  const fs::path dir = test_dir();
  // A unit cube of 6 quads, with texture/normal references and relative (negative) indices.
  const std::string cube =
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
      "vt 0 0\nvn 0 0 1\n"
      "f 1/1/1 4/1/1 3/1/1 2/1/1\n"  // bottom, facing -z
      "f 5//1 6//1 7//1 8//1\n"      // top
      "f -8 -7 -3 -4\n"              // front (y = 0): 1 2 6 5
      "f 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";
  const LoadedMesh m = load_mesh(write_file(dir, "cube.obj", cube));
  EXPECT_TRUE(m.report.issues.empty()) << m.report.summary();
  EXPECT_EQ(m.report.faces, 6u);
  EXPECT_EQ(m.report.polygons, 6u);
  EXPECT_EQ(m.mesh.triangles.size(), 12u);
  EXPECT_TRUE(m.report.closed);
  EXPECT_NEAR(m.report.signed_volume, 1.0, 1e-6);
}

// The index map: file vertex -> mesh vertex, -1 for the ones the loader drops (unreferenced,
// or used only by a degenerate face), the others renumbered in file order.
TEST(MeshIo, IndexMapFromFileVerticesToMeshVertices) {
  const fs::path dir = test_dir();
  const std::string obj =
      "v 9 9 9\n"                    // 0: unreferenced
      "v 0 0 0\nv 1 0 0\nv 0 1 0\n"  // 1-3: a triangle
      "v 5 5 5\n"                    // 4: only in the degenerate face
      "v 0 0 1\n"                    // 5
      "f 2 3 4\nf 2 4 6\nf 5 5 2\n";
  const LoadedMesh m = load_mesh(write_file(dir, "map.obj", obj));
  const std::vector<std::int64_t> want = {-1, 0, 1, 2, -1, 3};
  EXPECT_EQ(m.index_map, want);
  ASSERT_EQ(m.mesh.positions.size(), 4u);
  EXPECT_EQ(m.mesh.positions[0], Eigen::Vector3f(0, 0, 0));
  EXPECT_EQ(m.mesh.positions[3], Eigen::Vector3f(0, 0, 1));
  // A clean file maps every vertex to itself.
  const LoadedMesh clean = load_mesh(write_file(dir, "tet.obj", kTetObj));
  for (std::size_t i = 0; i < clean.index_map.size(); ++i)
    EXPECT_EQ(clean.index_map[i], static_cast<std::int64_t>(i));
  EXPECT_EQ(clean.index_map.size(), clean.mesh.positions.size());
}

// --- unreadable, unknown, empty ---------------------------------------------------------------

TEST(MeshIo, MissingFileDirectoryAndUnknownFormat) {
  const fs::path dir = test_dir();
  const std::string missing = (dir / "missing.obj").string();
  EXPECT_NE(std::string(load_error(missing).what()).find("does not exist"), std::string::npos);
  EXPECT_TRUE(check_mesh_file(missing).has("unreadable"));

  fs::create_directories(dir / "folder.obj");
  EXPECT_NE(std::string(load_error((dir / "folder.obj").string()).what()).find("directory"),
            std::string::npos);

  const std::string xyz = write_file(dir, "points.xyz", "0 0 0\n");
  const std::string message = load_error(xyz).what();
  EXPECT_NE(message.find("unknown mesh format '.xyz'"), std::string::npos) << message;
  EXPECT_NE(message.find(".obj, .ply, .off, .stl, .gltf or .glb"), std::string::npos) << message;
  EXPECT_TRUE(check_mesh_file(write_file(dir, "noext", kTetObj)).has("unknown-format"));
}

TEST(MeshIo, EmptyFilesInEachFormat) {
  const fs::path dir = test_dir();
  EXPECT_TRUE(check_mesh_file(write_file(dir, "empty.obj", "")).has("empty"));
  EXPECT_TRUE(check_mesh_file(write_file(dir, "comments.obj", "# nothing\n")).has("empty"));
  const ValidationReport no_faces =
      check_mesh_file(write_file(dir, "points.obj", "v 0 0 0\nv 1 0 0\n"));
  EXPECT_TRUE(no_faces.has("empty"));
  EXPECT_EQ(no_faces.vertices, 2u);
  EXPECT_TRUE(check_mesh_file(write_file(dir, "empty.off", "OFF\n0 0 0\n")).has("empty"));
  EXPECT_TRUE(
      check_mesh_file(write_file(dir, "empty.ply", ply_header("ascii", 0, 0))).has("empty"));
  EXPECT_TRUE(check_mesh_file(write_file(dir, "empty.stl", "solid x\nendsolid x\n")).has("empty"));
  EXPECT_TRUE(check_mesh_file(write_file(dir, "empty_binary.stl", binary_stl({}))).has("empty"));
  // A zero-byte OFF/PLY/STL is not even a header.
  EXPECT_TRUE(check_mesh_file(write_file(dir, "zero.off", "")).has_fatal());
  EXPECT_TRUE(check_mesh_file(write_file(dir, "zero.ply", "")).has_fatal());
  EXPECT_TRUE(check_mesh_file(write_file(dir, "zero.stl", "")).has_fatal());
  EXPECT_THROW(load_mesh((dir / "empty.obj").string()), InputError);
}

// --- NaN and infinity: OpenMesh's text readers drop or garble them ----------------------------

TEST(MeshIo, NonFiniteCoordinatesInEachFormat) {
  const fs::path dir = test_dir();
  const ValidationReport obj = check_mesh_file(write_file(
      dir, "nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nv 0 0 inf\nv 1e999 0 0\nf 1 2 3\nf 1 3 4\n"));
  EXPECT_EQ(count_of(obj, "non-finite-coordinate"), 3u) << obj.summary();
  EXPECT_NE(obj.fatal_message().find("line 2"), std::string::npos) << obj.fatal_message();
  EXPECT_EQ(obj.vertices, 5u);
  // Underflow is not infinity: a coordinate of 1e-999 is just 0.
  const LoadedMesh tiny =
      load_mesh(write_file(dir, "tiny.obj", "v 0 0 1e-999\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"));
  EXPECT_FALSE(tiny.report.has_fatal()) << tiny.report.summary();
  EXPECT_FALSE(tiny.report.has("non-finite-coordinate"));

  const ValidationReport off =
      check_mesh_file(write_file(dir, "nan.off", "OFF\n3 1 0\n0 0 0\nNaN 0 0\n0 1 0\n3 0 1 2\n"));
  EXPECT_EQ(count_of(off, "non-finite-coordinate"), 1u) << off.summary();

  const ValidationReport ply =
      check_mesh_file(write_file(dir, "nan.ply",
                                 ply_header("ascii", 4, 4) + "0 0 0\n1 0 0\n0 1 0\nnan 0 1\n" +
                                     kTetPlyBody.substr(kTetPlyBody.find("3 0 2 1"))));
  EXPECT_EQ(count_of(ply, "non-finite-coordinate"), 1u) << ply.summary();

  const ValidationReport plyb = check_mesh_file(write_file(
      dir, "inf.ply",
      binary_ply({kTet[0], kTet[1], kTet[2], {std::numeric_limits<float>::infinity(), 0, 1}},
                 {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}})));
  EXPECT_EQ(count_of(plyb, "non-finite-coordinate"), 1u) << plyb.summary();

  std::vector<Tri> tris = tet_triangles();
  tris[3][1].x() = std::numeric_limits<float>::quiet_NaN();
  const ValidationReport stlb = check_mesh_file(write_file(dir, "nan.stl", binary_stl(tris)));
  EXPECT_EQ(count_of(stlb, "non-finite-coordinate"), 1u) << stlb.summary();
  const ValidationReport stla = check_mesh_file(write_file(dir, "nan_ascii.stl", ascii_stl(tris)));
  EXPECT_EQ(count_of(stla, "non-finite-coordinate"), 1u) << stla.summary();

  const std::string message = load_error((dir / "nan.stl").string()).what();
  EXPECT_NE(message.find("NaN or infinite"), std::string::npos) << message;
}

TEST(MeshIo, MalformedRecords) {
  const fs::path dir = test_dir();
  const ValidationReport short_vertex =
      check_mesh_file(write_file(dir, "short.obj", "v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n"));
  EXPECT_TRUE(short_vertex.has("malformed"));
  EXPECT_NE(short_vertex.fatal_message().find("line 2"), std::string::npos);
  EXPECT_TRUE(check_mesh_file(write_file(dir, "badref.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 x 3\n"))
                  .has("malformed"));
  EXPECT_TRUE(check_mesh_file(write_file(dir, "noheader.off", "4 4 0\n")).has("malformed"));
  EXPECT_TRUE(
      check_mesh_file(write_file(dir, "noheader.ply", "format ascii 1.0\n")).has("malformed"));
  // Not ASCII ("solid") and not the size of the binary STL its header declares.
  EXPECT_TRUE(check_mesh_file(write_file(dir, "junk.stl", binary_stl(tet_triangles()) + "xx"))
                  .has("malformed"));
}

// --- out-of-range indices -------------------------------------------------------------------

TEST(MeshIo, OutOfRangeIndicesInEachFormat) {
  const fs::path dir = test_dir();
  const ValidationReport obj = check_mesh_file(
      write_file(dir, "range.obj", std::string(kTetObj) + "f 1 2 5\nf 0 1 2\nf -5 1 2\n"));
  EXPECT_EQ(count_of(obj, "index-out-of-range"), 3u) << obj.summary();
  const ValidationReport huge =
      check_mesh_file(write_file(dir, "huge.obj", std::string(kTetObj) + "f 1 2 99999999999\n"));
  EXPECT_TRUE(huge.has("index-out-of-range")) << huge.summary();

  const ValidationReport off = check_mesh_file(
      write_file(dir, "range.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 3\n"));
  EXPECT_EQ(count_of(off, "index-out-of-range"), 1u) << off.summary();

  const ValidationReport ply = check_mesh_file(
      write_file(dir, "range.ply", ply_header("ascii", 4, 5) + kTetPlyBody + "3 0 1 9\n"));
  EXPECT_EQ(count_of(ply, "index-out-of-range"), 1u) << ply.summary();

  const ValidationReport plyb = check_mesh_file(
      write_file(dir, "range_binary.ply",
                 binary_ply({kTet[0], kTet[1], kTet[2], kTet[3]}, {{0, 2, 1}, {0, 1, -1}})));
  EXPECT_EQ(count_of(plyb, "index-out-of-range"), 1u) << plyb.summary();

  const std::string message = load_error((dir / "range.off").string()).what();
  EXPECT_NE(message.find("does not exist"), std::string::npos) << message;
}

// --- truncation ---------------------------------------------------------------------------

TEST(MeshIo, TruncatedFilesInEachFormat) {
  const fs::path dir = test_dir();
  const std::string stl = binary_stl(tet_triangles());
  // Cut inside the last triangle: OpenMesh would take it for ASCII and read nothing.
  const ValidationReport stlb =
      check_mesh_file(write_file(dir, "cut.stl", stl.substr(0, stl.size() - 30)));
  EXPECT_TRUE(stlb.has("truncated")) << stlb.summary();
  EXPECT_NE(stlb.fatal_message().find("declares 4 triangles"), std::string::npos)
      << stlb.fatal_message();
  // Header claims more triangles than present.
  EXPECT_TRUE(check_mesh_file(write_file(dir, "short.stl", binary_stl(tet_triangles(), 6)))
                  .has("truncated"));
  // Shorter than the header.
  EXPECT_TRUE(check_mesh_file(write_file(dir, "tiny.stl", stl.substr(0, 40))).has("truncated"));

  const std::string ascii = ascii_stl(tet_triangles());
  EXPECT_TRUE(check_mesh_file(write_file(dir, "noend.stl", ascii_stl(tet_triangles(), false)))
                  .has("truncated"));
  EXPECT_TRUE(
      check_mesh_file(write_file(dir, "midfacet.stl", ascii.substr(0, ascii.find("endloop") - 20)))
          .has("truncated"));

  const std::string ply = binary_ply({kTet[0], kTet[1], kTet[2], kTet[3]},
                                     {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}});
  const ValidationReport plyb =
      check_mesh_file(write_file(dir, "cut.ply", ply.substr(0, ply.size() - 5)));
  EXPECT_TRUE(plyb.has("truncated")) << plyb.summary();
  EXPECT_NE(plyb.fatal_message().find("record 3 of 4"), std::string::npos) << plyb.fatal_message();
  const std::string plya = ply_header("ascii", 4, 4) + kTetPlyBody;
  EXPECT_TRUE(check_mesh_file(write_file(dir, "cut_ascii.ply", plya.substr(0, plya.size() - 4)))
                  .has("truncated"));
  EXPECT_TRUE(
      check_mesh_file(write_file(dir, "header.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"))
          .has("truncated"));

  const std::string off(kTetOff);
  EXPECT_TRUE(
      check_mesh_file(write_file(dir, "cut.off", off.substr(0, off.size() - 3))).has("truncated"));
  EXPECT_TRUE(check_mesh_file(write_file(dir, "cut_vertices.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n"))
                  .has("truncated"));

  const std::string message = load_error((dir / "cut.stl").string()).what();
  EXPECT_NE(message.find("bytes"), std::string::npos) << message;
}

// --- faces the readers drop silently are still counted --------------------------------------

TEST(MeshIo, DegenerateFacesAreCountedEvenWhenTheReaderDropsThem) {
  const fs::path dir = test_dir();
  // OBJ: OpenMesh drops "f 1 1 2" and "f 1 2" without a word.
  const LoadedMesh obj =
      load_mesh(write_file(dir, "deg.obj", std::string(kTetObj) + "f 1 1 2\nf 1 2\n"));
  EXPECT_EQ(obj.report.faces, 6u);
  EXPECT_EQ(count_of(obj.report, "degenerate-face"), 2u) << obj.report.summary();
  EXPECT_EQ(obj.mesh.triangles.size(), 4u);
  EXPECT_TRUE(obj.report.closed);

  // STL: a triangle with two equal corners vanishes in OpenMesh's vertex merging.
  std::vector<Tri> tris = tet_triangles();
  tris.push_back({kTet[0], kTet[0], kTet[1]});
  for (const char* name : {"deg_binary.stl", "deg_ascii.stl"}) {
    const std::string bytes =
        std::string(name) == "deg_binary.stl" ? binary_stl(tris) : ascii_stl(tris);
    const LoadedMesh stl = load_mesh(write_file(dir, name, bytes));
    EXPECT_EQ(stl.report.faces, 5u) << name;
    EXPECT_EQ(count_of(stl.report, "degenerate-face"), 1u) << name << stl.report.summary();
    EXPECT_EQ(stl.mesh.triangles.size(), 4u) << name;
  }

  // OFF and PLY pass repeated indices through: validation sees and drops them itself.
  const LoadedMesh off = load_mesh(write_file(dir, "deg.off",
                                              "OFF\n4 6 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 "
                                              "0 1 3\n3 0 3 2\n3 1 2 3\n3 0 0 1\n2 0 1\n"));
  EXPECT_EQ(count_of(off.report, "degenerate-face"), 2u) << off.report.summary();
  const LoadedMesh ply =
      load_mesh(write_file(dir, "deg.ply", ply_header("ascii", 4, 5) + kTetPlyBody + "3 1 1 2\n"));
  EXPECT_EQ(count_of(ply.report, "degenerate-face"), 1u) << ply.report.summary();
}

TEST(MeshIo, AllDegenerateIsFatal) {
  const fs::path dir = test_dir();
  const std::string path =
      write_file(dir, "line.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n");
  const std::string message = load_error(path).what();
  EXPECT_NE(message.find("degenerate"), std::string::npos) << message;
}

// --- non-manifold and orientation problems survive loading (OpenMesh's add_face would drop them)

TEST(MeshIo, NonManifoldFacesAreKeptAndReported) {
  const fs::path dir = test_dir();
  // Tetrahedron plus a fin on edge 2-3 (three faces on it): OpenMesh's add_face would drop it.
  const std::string text = std::string(kTetObj) + "v 1 1 1\nf 2 3 5\n";
  const LoadedMesh fin = load_mesh(write_file(dir, "fin.obj", text));
  EXPECT_EQ(count_of(fin.report, "non-manifold-edge"), 1u) << fin.report.summary();
  EXPECT_EQ(count_of(fin.report, "boundary-edge"), 2u);
  EXPECT_EQ(fin.mesh.triangles.size(), 5u);  // the fin is kept

  const std::string flipped =
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
  const LoadedMesh bad = load_mesh(write_file(dir, "flipped.obj", flipped));
  EXPECT_EQ(count_of(bad.report, "inconsistent-orientation"), 3u) << bad.report.summary();
  EXPECT_EQ(bad.mesh.triangles.size(), 4u);
}

TEST(MeshIo, InwardFacingMeshIsAWarning) {
  const fs::path dir = test_dir();
  const LoadedMesh m = load_mesh(
      write_file(dir, "inward.off",
                 "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 3 1\n3 0 2 3\n3 1 3 2\n"));
  EXPECT_EQ(count_of(m.report, "inward-facing"), 1u) << m.report.summary();
  EXPECT_LT(m.report.signed_volume, 0.0);
  EXPECT_FALSE(m.report.has_fatal());
}

TEST(MeshIo, OffCommentLinesAreRefusedNotGarbage) {
  // The OFF format allows comment lines; OpenMesh 9.0's reader misreads the whole file when it
  // meets one (and, with stale counts, can allocate without bound). The census refuses them
  // before OpenMesh reads: better than baking garbage.
  const fs::path dir = test_dir();
  const ValidationReport r =
      check_mesh_file(write_file(dir, "comment.off",
                                 "OFF\n# made by hand\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 "
                                 "1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n"));
  ASSERT_TRUE(r.has_fatal());
  EXPECT_NE(r.fatal_message().find("a comment line inside OFF data"), std::string::npos)
      << r.summary();
}

// --- OpenMesh's own messages do not reach the terminal ------------------------------------

TEST(MeshIo, OpenMeshChatterIsCapturedAndStreamsRestored) {
  const fs::path dir = test_dir();
  // The OBJ reader complains on omerr about a missing material library.
  const std::string path =
      write_file(dir, "mtl.obj", "mtllib missing.mtl\n" + std::string(kTetObj));
  ::testing::internal::CaptureStderr();
  const LoadedMesh m = load_mesh(path);
  omerr() << "after-load" << std::endl;  // proves omerr is connected to stderr again
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(m.mesh.triangles.size(), 4u);
  EXPECT_EQ(err.find("missing.mtl"), std::string::npos) << err;
  EXPECT_NE(err.find("after-load"), std::string::npos) << err;
}

// --- writing ---------------------------------------------------------------------------

std::vector<Eigen::Vector3f> sorted_positions(std::vector<Eigen::Vector3f> p) {
  std::sort(p.begin(), p.end(), [](const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
  });
  return p;
}

TEST(MeshIo, RoundTripsEveryFormatExactly) {
  const fs::path dir = test_dir();
  const Mesh sphere = make_sphere(2);
  for (const char* ext : {"obj", "off", "ply", "stl"}) {
    SCOPED_TRACE(ext);
    const std::string path = (dir / (std::string("sphere.") + ext)).string();
    save_mesh(path, sphere);
    const LoadedMesh back = load_mesh(path);
    EXPECT_TRUE(back.report.issues.empty()) << back.report.summary();
    ASSERT_EQ(back.mesh.positions.size(), sphere.positions.size());
    EXPECT_EQ(back.mesh.triangles.size(), sphere.triangles.size());
    // STL stores corners, so vertex order may change; positions must survive bit for bit.
    EXPECT_EQ(sorted_positions(back.mesh.positions), sorted_positions(sphere.positions));
    if (std::string(ext) != "stl") {
      EXPECT_EQ(back.mesh.positions, sphere.positions);
      EXPECT_EQ(back.mesh.triangles, sphere.triangles);
    }
    EXPECT_GT(back.report.signed_volume, 0.0);  // orientation survives
  }
}

TEST(MeshIo, WritesNormalsWhenTheMeshHasFrames) {
  const fs::path dir = test_dir();
  Mesh m = make_sphere(1);
  const std::string plain = (dir / "plain.obj").string();
  save_mesh(plain, m);
  compute_frames(m);
  const std::string with = (dir / "normals.obj").string();
  save_mesh(with, m);
  auto text = [](const std::string& p) {
    std::ifstream in(p);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  EXPECT_EQ(text(plain).find("\nvn "), std::string::npos);
  EXPECT_NE(text(with).find("\nvn "), std::string::npos);
}

TEST(MeshIo, WritesNonManifoldMeshesAsTheyAre) {
  const fs::path dir = test_dir();
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
  m.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};  // three faces on edge 0-1
  const std::string path = (dir / "fin.ply").string();
  save_mesh(path, m);
  const LoadedMesh back = load_mesh(path);
  EXPECT_EQ(back.mesh.triangles, m.triangles);
  EXPECT_EQ(count_of(back.report, "non-manifold-edge"), 1u);
}

TEST(MeshIo, SaveIsAtomicAndCleansUp) {
  const fs::path dir = test_dir();
  const std::string path = (dir / "out.obj").string();
  write_file(dir, "out.obj", "old contents\n");
  save_mesh(path, make_sphere(0));
  EXPECT_EQ(load_mesh(path).mesh.positions.size(), 12u);  // replaced
  // Nothing but the target is left in the directory.
  std::size_t entries = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    ++entries;
    EXPECT_EQ(e.path().filename(), "out.obj");
  }
  EXPECT_EQ(entries, 1u);

  // Unknown extension: refused before anything is written, the old file untouched.
  EXPECT_THROW(save_mesh((dir / "out.xyz").string(), make_sphere(0)), InputError);
  EXPECT_FALSE(fs::exists(dir / "out.xyz"));

  // Missing directory: an InputError naming the file, and no temporary left behind.
  const std::string nowhere = (dir / "no" / "such" / "dir" / "m.obj").string();
  try {
    save_mesh(nowhere, make_sphere(0));
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.subject(), nowhere);
  }
  EXPECT_FALSE(fs::exists(dir / "no"));
}

}  // namespace
}  // namespace prt

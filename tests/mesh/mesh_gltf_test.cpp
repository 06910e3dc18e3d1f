// glTF 2.0 input (host/mesh/mesh_gltf.h) through load_mesh and check_mesh_file: a tetrahedron
// written by the test as .glb and as .gltf with an external buffer, node transforms, several
// primitives, strips and fans, and every refused or invalid case with its message.
#include "host/mesh/mesh_gltf.h"

#include "host/core/error.h"
#include "host/mesh/mesh_io.h"
#include "tests/test_support.h"

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

namespace prt {
namespace {

using nlohmann::json;
using test::expect_input_error;
using test::read_bytes;
using test::write_bytes;

const float kTet[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
const std::uint16_t kTetFaces[12] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};  // outward

template <class T>
void put(std::string& out, const T* values, std::size_t n) {
  out.append(reinterpret_cast<const char*>(values), n * sizeof(T));
}

// A glTF document and its one buffer: the tetrahedron, positions at byte 0 (48 bytes, accessor
// 0, bufferView 0), unsigned short indices at byte 48 (24 bytes, accessor 1, bufferView 1).
struct Gltf {
  json doc;
  std::string bin;
};

Gltf tetrahedron() {
  Gltf g;
  put(g.bin, &kTet[0][0], 12);
  put(g.bin, kTetFaces, 12);
  g.doc = {{"asset", {{"version", "2.0"}}},
           {"scene", 0},
           {"scenes", {{{"nodes", {0}}}}},
           {"nodes", {{{"mesh", 0}}}},
           {"meshes", {{{"primitives", {{{"attributes", {{"POSITION", 0}}}, {"indices", 1}}}}}}},
           {"buffers", {{{"byteLength", 72}}}},
           {"bufferViews",
            {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 48}, {"target", 34962}},
             {{"buffer", 0}, {"byteOffset", 48}, {"byteLength", 24}, {"target", 34963}}}},
           {"accessors",
            {{{"bufferView", 0},
              {"componentType", 5126},
              {"count", 4},
              {"type", "VEC3"},
              {"min", {0, 0, 0}},
              {"max", {1, 1, 1}}},
             {{"bufferView", 1}, {"componentType", 5123}, {"count", 12}, {"type", "SCALAR"}}}}};
  return g;
}

void put_u32(std::string& out, std::uint32_t v) { put(out, &v, 1); }

// The .glb container: header, JSON chunk (space padded), BIN chunk (zero padded).
std::string glb(const Gltf& g) {
  std::string text = g.doc.dump();
  text.resize((text.size() + 3) / 4 * 4, ' ');
  std::string bin = g.bin;
  bin.resize((bin.size() + 3) / 4 * 4, '\0');
  std::string out;
  put_u32(out, 0x46546C67);
  put_u32(out, 2);
  put_u32(out,
          static_cast<std::uint32_t>(12 + 8 + text.size() + (bin.empty() ? 0 : 8 + bin.size())));
  put_u32(out, static_cast<std::uint32_t>(text.size()));
  put_u32(out, 0x4E4F534A);
  out += text;
  if (!bin.empty()) {
    put_u32(out, static_cast<std::uint32_t>(bin.size()));
    put_u32(out, 0x004E4942);
    out += bin;
  }
  return out;
}

class GltfTest : public test::TempDirTest {
 protected:
  GltfTest() : TempDirTest("mesh_gltf_test") {}
  std::string write_glb(const Gltf& g, const std::string& name = "mesh.glb") {
    write_bytes(path(name), glb(g));
    return path(name);
  }
  // A .gltf with its buffer in `bin_name` beside it.
  std::string write_gltf(Gltf g, const std::string& bin_name = "mesh.bin") {
    g.doc["buffers"][0]["uri"] = bin_name;
    write_bytes(path(bin_name), g.bin);
    write_bytes(path("mesh.gltf"), g.doc.dump(2));
    return path("mesh.gltf");
  }
  // Expects load_mesh to refuse `file` with `code` in the report and `needle` in the message.
  void expect_refused(const std::string& file, const std::string& code, const std::string& needle) {
    expect_input_error([&] { load_mesh(file); }, file, needle);
    const ValidationReport r = check_mesh_file(file);
    EXPECT_TRUE(r.has(code)) << r.summary();
  }
};

void expect_tetrahedron(const LoadedMesh& m, const Eigen::Matrix3f& a = Eigen::Matrix3f::Identity(),
                        const Eigen::Vector3f& t = Eigen::Vector3f::Zero()) {
  ASSERT_EQ(m.mesh.positions.size(), 4u);
  ASSERT_EQ(m.mesh.triangles.size(), 4u);
  for (int v = 0; v < 4; ++v) {
    const Eigen::Vector3f expected = a * Eigen::Vector3f(kTet[v][0], kTet[v][1], kTet[v][2]) + t;
    EXPECT_LT((m.mesh.positions[static_cast<std::size_t>(v)] - expected).norm(), 1e-6f) << v;
  }
  EXPECT_TRUE(m.report.closed);
  EXPECT_GT(m.report.signed_volume, 0.0);  // outward, whatever the transform's handedness
  EXPECT_FALSE(m.report.has("inward-facing"));
  EXPECT_FALSE(m.report.has_warnings()) << m.report.summary();
}

TEST_F(GltfTest, GlbTetrahedronLoads) {
  const LoadedMesh m = load_mesh(write_glb(tetrahedron()));
  expect_tetrahedron(m);
  for (int f = 0; f < 4; ++f)
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(m.mesh.triangles[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)],
                kTetFaces[3 * f + k]);
  EXPECT_EQ(m.report.vertices, 4u);
  EXPECT_EQ(m.report.faces, 4u);
}

// Colour: COLOR_0 (here normalized unsigned bytes) times the material's baseColorFactor, both
// linear; without either, none; a COLOR_0 of another type is refused.
TEST_F(GltfTest, VertexColoursAreColour0TimesTheBaseColourFactor) {
  EXPECT_TRUE(load_mesh(write_glb(tetrahedron())).colour.vertex_colours.empty());
  Gltf g = tetrahedron();
  const std::uint8_t rgba[4][4] = {{255, 0, 0, 255}, {0, 255, 0, 255}, {0, 0, 255, 255},
                                   {51, 102, 255, 0}};
  put(g.bin, &rgba[0][0], 16);
  g.doc["buffers"][0]["byteLength"] = 88;
  g.doc["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", 72}, {"byteLength", 16}});
  g.doc["accessors"].push_back(
      {{"bufferView", 2}, {"componentType", 5121}, {"normalized", true}, {"count", 4}, {"type", "VEC4"}});
  g.doc["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"] = 2;
  g.doc["meshes"][0]["primitives"][0]["material"] = 0;
  g.doc["materials"] = {{{"pbrMetallicRoughness", {{"baseColorFactor", {0.5, 1.0, 0.25, 1.0}}}}}};
  const LoadedMesh m = load_mesh(write_glb(g));
  ASSERT_EQ(m.colour.vertex_colours.size(), 4u);
  EXPECT_EQ(m.colour.coloured, 4u);
  EXPECT_EQ(m.colour.colour_type, "float");
  EXPECT_EQ(m.colour.vertex_colours[0], Eigen::Vector3d(0.5, 0, 0));
  constexpr double kByteScaling = 1e-15;  // b x (1 / 255.0) against the decimal
  EXPECT_LT((m.colour.vertex_colours[3] - Eigen::Vector3d(0.5 * 0.2, 0.4, 0.25)).norm(), kByteScaling);
  g.doc["accessors"][2]["normalized"] = false;
  expect_refused(write_glb(g, "bad.glb"), "unsupported-feature", "COLOR_0");
}

TEST_F(GltfTest, GltfWithExternalBufferLoadsAndExtensionIsCaseInsensitive) {
  expect_tetrahedron(load_mesh(write_gltf(tetrahedron())));
  Gltf g = tetrahedron();
  write_bytes(path("UPPER.GLB"), glb(g));
  expect_tetrahedron(load_mesh(path("UPPER.GLB")));
}

TEST_F(GltfTest, UnsignedByteAndIntIndicesAndNonIndexedPrimitives) {
  for (int type : {5121, 5125}) {
    Gltf g = tetrahedron();
    g.bin.resize(48);
    for (std::uint16_t i : kTetFaces) {
      if (type == 5121) {
        g.bin += static_cast<char>(i);
      } else {
        const std::uint32_t v = i;
        put(g.bin, &v, 1);
      }
    }
    g.doc["buffers"][0]["byteLength"] = g.bin.size();
    g.doc["bufferViews"][1]["byteLength"] = g.bin.size() - 48;
    g.doc["accessors"][1]["componentType"] = type;
    expect_tetrahedron(load_mesh(write_glb(g)));
  }
  // No indices: the vertices in order, three a triangle (one triangle here).
  Gltf g = tetrahedron();
  g.doc["accessors"][0]["count"] = 3;
  g.doc["meshes"][0]["primitives"][0].erase("indices");
  const LoadedMesh m = load_mesh(write_glb(g));
  ASSERT_EQ(m.mesh.triangles.size(), 1u);
  EXPECT_EQ(m.mesh.triangles[0], (std::array<std::uint32_t, 3>{0, 1, 2}));
}

TEST_F(GltfTest, NodeTransformOfTheOneInstanceIsApplied) {
  Gltf g = tetrahedron();
  g.doc["nodes"] = {
      {{"children", {1}}, {"translation", {1, 2, 3}}},
      {{"mesh", 0}, {"scale", {2, 2, 2}}, {"rotation", {0, 0, std::sqrt(0.5), std::sqrt(0.5)}}}};
  Eigen::Matrix3f a;  // 90 degrees about z, then scaled by 2
  a << 0, -2, 0, 2, 0, 0, 0, 0, 2;
  expect_tetrahedron(load_mesh(write_glb(g)), a, Eigen::Vector3f(1, 2, 3));
  // A matrix (column-major), mirroring x: the winding is reversed so the faces still face out.
  g.doc["nodes"] = {{{"mesh", 0}, {"matrix", {-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 5, 0, 0, 1}}}};
  const LoadedMesh m = load_mesh(write_glb(g));
  expect_tetrahedron(m, Eigen::Vector3f(-1, 1, 1).asDiagonal(), Eigen::Vector3f(5, 0, 0));
  EXPECT_EQ(m.mesh.triangles[0], (std::array<std::uint32_t, 3>{1, 2, 0}));
}

TEST_F(GltfTest, NoInstanceOrSeveralInstancesUseTheMeshCoordinates) {
  Gltf g = tetrahedron();
  g.doc.erase("nodes");
  g.doc.erase("scenes");
  g.doc.erase("scene");
  expect_tetrahedron(load_mesh(write_glb(g)));
  g = tetrahedron();
  g.doc["nodes"] = {{{"mesh", 0}, {"translation", {1, 0, 0}}},
                    {{"mesh", 0}, {"translation", {2, 0, 0}}}};
  const LoadedMesh m = load_mesh(write_glb(g));
  EXPECT_EQ(m.mesh.positions[1], Eigen::Vector3f(1, 0, 0));
  const ValidationIssue* issue = m.report.find("instanced-mesh");
  ASSERT_NE(issue, nullptr) << m.report.summary();
  EXPECT_EQ(issue->count, 2u);
  EXPECT_EQ(issue->severity, Severity::Warning);
}

TEST_F(GltfTest, PrimitivesSharingPositionsShareVerticesAndOthersAppend) {
  Gltf g = tetrahedron();
  // Two primitives over the same positions: faces 0-1 and faces 2-3 (index bytes 48 and 60).
  g.doc["bufferViews"][1].erase("target");
  g.doc["accessors"][1]["count"] = 6;
  g.doc["accessors"].push_back({{"bufferView", 1},
                                {"byteOffset", 12},
                                {"componentType", 5123},
                                {"count", 6},
                                {"type", "SCALAR"}});
  g.doc["meshes"][0]["primitives"].push_back({{"attributes", {{"POSITION", 0}}}, {"indices", 2}});
  expect_tetrahedron(load_mesh(write_glb(g)));
  // The second primitive on its own copy of the positions: 8 vertices, two open halves.
  g.doc["accessors"].push_back(g.doc["accessors"][0]);
  g.doc["meshes"][0]["primitives"][1]["attributes"]["POSITION"] = 3;
  const LoadedMesh m = load_mesh(write_glb(g));
  EXPECT_EQ(m.report.vertices, 8u);
  EXPECT_EQ(m.mesh.triangles.size(), 4u);
  EXPECT_EQ(m.mesh.triangles[2], (std::array<std::uint32_t, 3>{4, 7, 6}));
}

TEST_F(GltfTest, StripsAndFansUnrollAsTheSpecSays) {
  Gltf g = tetrahedron();
  g.doc["accessors"][1]["count"] = 4;
  g.bin.replace(48, 8, std::string("\0\0\1\0\2\0\3\0", 8));  // indices 0 1 2 3
  g.doc["meshes"][0]["primitives"][0]["mode"] = 5;           // strip: (0 1 2), (1 3 2)
  LoadedMesh m = load_mesh(write_glb(g));
  ASSERT_EQ(m.mesh.triangles.size(), 2u);
  EXPECT_EQ(m.mesh.triangles[0], (std::array<std::uint32_t, 3>{0, 1, 2}));
  EXPECT_EQ(m.mesh.triangles[1], (std::array<std::uint32_t, 3>{1, 3, 2}));
  g.doc["meshes"][0]["primitives"][0]["mode"] = 6;  // fan: (1 2 0), (2 3 0)
  m = load_mesh(write_glb(g));
  ASSERT_EQ(m.mesh.triangles.size(), 2u);
  EXPECT_EQ(m.mesh.triangles[0], (std::array<std::uint32_t, 3>{1, 2, 0}));
  EXPECT_EQ(m.mesh.triangles[1], (std::array<std::uint32_t, 3>{2, 3, 0}));
}

// ---- Refused features ------------------------------------------------------------------------

TEST_F(GltfTest, CompressionIsRefusedNamingTheExtension) {
  Gltf g = tetrahedron();
  g.doc["extensionsUsed"] = {"KHR_draco_mesh_compression"};
  g.doc["extensionsRequired"] = {"KHR_draco_mesh_compression"};
  g.doc["meshes"][0]["primitives"][0]["extensions"] = {
      {"KHR_draco_mesh_compression", {{"bufferView", 1}, {"attributes", {{"POSITION", 0}}}}}};
  expect_refused(write_glb(g), "unsupported-feature", "Draco (KHR_draco_mesh_compression)");
  g = tetrahedron();
  g.doc["extensionsUsed"] = {"EXT_meshopt_compression"};
  g.doc["bufferViews"][0]["extensions"] = {{"EXT_meshopt_compression",
                                            {{"buffer", 0},
                                             {"byteLength", 48},
                                             {"byteStride", 12},
                                             {"count", 4},
                                             {"mode", "ATTRIBUTES"}}}};
  expect_refused(write_glb(g), "unsupported-feature", "meshoptimizer (EXT_meshopt_compression)");
  g = tetrahedron();
  g.doc["extensionsRequired"] = {"KHR_mesh_quantization"};
  expect_refused(write_glb(g), "unsupported-feature", "KHR_mesh_quantization");
  g.doc["extensionsRequired"] = {"EXT_something_else"};
  expect_refused(write_glb(g), "unsupported-feature", "requires the extension EXT_something_else");
}

TEST_F(GltfTest, PointsAndLinesAreRefused) {
  for (const auto& [mode, name] : std::vector<std::pair<int, std::string>>{
           {0, "points"}, {1, "lines"}, {2, "a line loop"}, {3, "a line strip"}}) {
    Gltf g = tetrahedron();
    g.doc["meshes"][0]["primitives"][0]["mode"] = mode;
    expect_refused(write_glb(g), "unsupported-feature", "primitive 0 of the mesh is " + name);
  }
}

TEST_F(GltfTest, SeveralMeshesAreRefusedAndSeveralScenesAccepted) {
  Gltf g = tetrahedron();
  g.doc["meshes"].push_back(g.doc["meshes"][0]);
  expect_refused(write_glb(g), "unsupported-feature", "holds 2 meshes");
  g = tetrahedron();
  g.doc["scenes"].push_back({{"nodes", json::array()}});
  expect_tetrahedron(load_mesh(write_glb(g)));
}

TEST_F(GltfTest, SparseAndBufferlessAccessorsAreRefused) {
  Gltf g = tetrahedron();
  g.doc["accessors"][0]["sparse"] = {{"count", 1},
                                     {"indices", {{"bufferView", 1}, {"componentType", 5123}}},
                                     {"values", {{"bufferView", 0}}}};
  expect_refused(write_glb(g), "unsupported-feature", "is a sparse accessor");
  g = tetrahedron();
  g.doc["accessors"][0].erase("bufferView");
  expect_refused(write_glb(g), "unsupported-feature", "has no bufferView");
}

TEST_F(GltfTest, NonFloatPositionsAndDisallowedIndexTypesAreRefused) {
  Gltf g = tetrahedron();
  g.doc["accessors"][0]["componentType"] = 5123;
  expect_refused(write_glb(g), "unsupported-feature", "is not float VEC3");
  g = tetrahedron();
  g.doc["accessors"][0]["type"] = "VEC2";
  expect_refused(write_glb(g), "unsupported-feature", "is not float VEC3");
  for (int type : {5120, 5122, 5126}) {
    g = tetrahedron();
    g.doc["accessors"][1]["componentType"] = type;
    if (type == 5126) g.doc["accessors"][1]["count"] = 6;
    expect_refused(write_glb(g), "malformed",
                   "componentType " + std::to_string(type) + ", which glTF does not allow");
  }
}

// ---- Bad files -------------------------------------------------------------------------------

TEST_F(GltfTest, MissingExternalBufferIsUnreadableNamingIt) {
  const std::string file = write_gltf(tetrahedron(), "gone.bin");
  std::filesystem::remove(path("gone.bin"));
  expect_refused(file, "unreadable", "gone.bin");
  // A buffer file shorter than its byteLength.
  write_bytes(path("gone.bin"), tetrahedron().bin.substr(0, 40));
  expect_refused(file, "truncated", "gone.bin");
}

TEST_F(GltfTest, TruncatedOrInconsistentGlbIsRefused) {
  const std::string bytes = glb(tetrahedron());
  for (std::size_t cut : {std::size_t{0}, std::size_t{7}, std::size_t{12}, std::size_t{16},
                          bytes.size() - 80, bytes.size() - 1}) {
    write_bytes(path("cut.glb"), bytes.substr(0, cut));
    expect_input_error([&] { load_mesh(path("cut.glb")); }, path("cut.glb"), "");
    const ValidationReport r = check_mesh_file(path("cut.glb"));
    EXPECT_TRUE(r.has("truncated")) << cut << ": " << r.summary();
  }
  // The header's length fixed to the cut size: the last chunk still reaches past the end.
  std::string cut = bytes.substr(0, bytes.size() - 4);
  const auto length = static_cast<std::uint32_t>(cut.size());
  std::memcpy(&cut[8], &length, 4);
  write_bytes(path("cut.glb"), cut);
  expect_refused(path("cut.glb"), "truncated", "chunk 1 of the binary glTF file declares");
  write_bytes(path("long.glb"), bytes + std::string(4, '\0'));
  expect_refused(path("long.glb"), "malformed", "trailing data");
  std::string v1 = bytes;
  v1[4] = 1;
  write_bytes(path("v1.glb"), v1);
  expect_refused(path("v1.glb"), "unsupported-feature", "binary glTF version 1");
  write_bytes(path("text.glb"), tetrahedron().doc.dump());
  expect_refused(path("text.glb"), "malformed", "no 'glTF' magic");
}

TEST_F(GltfTest, BadJsonAndAccessorsOutsideTheirBufferAreMalformed) {
  write_bytes(path("bad.gltf"), "{\"asset\": {\"version\": \"2.0\"}, \"meshes\": [");
  expect_refused(path("bad.gltf"), "malformed", "tinygltf could not read the file");
  Gltf g = tetrahedron();
  g.doc["accessors"][0]["count"] = 5;  // 60 bytes from a 48-byte view
  expect_refused(write_glb(g), "malformed", "reaches past the end of bufferView 0");
  g = tetrahedron();
  g.doc["accessors"][1]["count"] = 11;
  expect_refused(write_glb(g), "malformed", "has 11 indices, not a multiple of 3");
  g = tetrahedron();
  g.doc["nodes"] = {{{"mesh", 0}, {"children", {1}}}, {{"children", {0}}}};
  expect_refused(write_glb(g), "malformed", "");
  g = tetrahedron();
  g.doc.erase("meshes");
  g.doc["nodes"] = json::array();
  expect_refused(write_glb(g), "empty", "the file holds no mesh");
}

TEST_F(GltfTest, ValidationAppliesToGltfSoups) {
  Gltf g = tetrahedron();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(&g.bin[4], &nan, 4);
  expect_refused(write_glb(g), "non-finite-coordinate", "");
  g = tetrahedron();
  g.bin[48] = 9;  // index 9 of 4 vertices
  expect_refused(write_glb(g), "index-out-of-range", "0-based vertex index 9");
  g = tetrahedron();
  g.doc["meshes"][0]["primitives"] = json::array();
  expect_refused(write_glb(g), "empty", "");
  // A degenerate face is dropped with a warning, as for every format.
  g = tetrahedron();
  g.bin[48 + 2] = 0;  // face 0 becomes (0, 0, 1)
  const LoadedMesh m = load_mesh(write_glb(g));
  EXPECT_TRUE(m.report.has("degenerate-face")) << m.report.summary();
  EXPECT_EQ(m.mesh.triangles.size(), 3u);
}

}  // namespace
}  // namespace prt

// Tests of host/io/vertex_albedo.h: vertex colours from PLY (uchar: sRGB, float: linear) and
// OBJ, textures sampled over the one-ring (a constant texture gives the constant, a fine checker
// averages, sRGB texels are decoded), the automatic choice, the loader's dropped vertices, and
// every bad input named with its file.
#include "host/io/vertex_albedo.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "host/core/colour.h"
#include "host/io/image_io.h"
#include "tests/test_maps.h"
#include "tests/test_support.h"

namespace prt {
namespace {

// float storage of a decoded value.
constexpr float kFloatRounding = 1e-6f;
// A weighted mean of equal texels in double, rounded to float.
constexpr float kConstantTexture = 1e-6f;

class VertexAlbedoTest : public test::TempDirTest {
 protected:
  VertexAlbedoTest() : TempDirTest("vertex_albedo_test") {}

  std::string write(const std::string& name, const std::string& text) {
    test::write_bytes(path(name), text);
    return path(name);
  }
  // A unit square of two triangles with corners' texture coordinates (u0..u1) x (v0..v1).
  std::string square_obj(const std::string& name, float u0, float u1, const std::string& mtl = "") {
    const std::string a = std::to_string(u0), b = std::to_string(u1);
    return write(name, (mtl.empty() ? "" : "mtllib " + mtl + "\nusemtl m\n") +
                           "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt " + a + " " + a + "\nvt " + b +
                           " " + a + "\nvt " + b + " " + b + "\nvt " + a + " " + b +
                           "\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n");
  }
  VertexAlbedo albedo_of(const std::string& mesh, const std::string& from) {
    return vertex_albedo(load_mesh(mesh), mesh, parse_albedo_from(from));
  }
};

std::string ply(const std::string& type, const std::string& rows) {
  return "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
         "property float z\nproperty " +
         type + " red\nproperty " + type + " green\nproperty " + type +
         " blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n" + rows +
         "3 0 1 2\n";
}

// Binary (an ASCII "nan" would derail OpenMesh's reader before the colour is seen): three
// vertices with float colours, the first one's red NaN, and one face.
std::string binary_ply_with_nan_colour() {
  std::string s =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float "
      "y\nproperty float z\nproperty float red\nproperty float green\nproperty float "
      "blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const float v[3][6] = {{0, 0, 0, NAN, 0, 0}, {1, 0, 0, 0, 0, 0}, {0, 1, 0, 0, 0, 0}};
  s.append(reinterpret_cast<const char*>(v), sizeof v);
  s.push_back(3);
  const std::int32_t face[3] = {0, 1, 2};
  s.append(reinterpret_cast<const char*>(face), sizeof face);
  return s;
}

TEST_F(VertexAlbedoTest, PlyUcharColoursAreSrgbDecoded) {
  const std::string mesh =
      write("c.ply", ply("uchar", "0 0 0 255 128 0\n1 0 0 10 20 30\n0 1 0 1 2 3\n"));
  const VertexAlbedo a = albedo_of(mesh, "auto");
  ASSERT_EQ(a.albedo.size(), 3u);
  EXPECT_EQ(a.albedo[0].x(), 1.0f);
  EXPECT_NEAR(a.albedo[0].y(), srgb_to_linear(128.0 / 255.0), kFloatRounding);
  EXPECT_EQ(a.albedo[0].z(), 0.0f);
  EXPECT_NEAR(a.albedo[1].z(), srgb_to_linear(30.0 / 255.0), kFloatRounding);
  EXPECT_NE(a.description.find("uchar, sRGB decoded"), std::string::npos) << a.description;
}

TEST_F(VertexAlbedoTest, PlyAndObjFloatColoursAreLinear) {
  const std::string p =
      write("f.ply", ply("float", "0 0 0 0.5 0.25 0.125\n1 0 0 0.2 0.3 0.4\n0 1 0 1 0 1\n"));
  const VertexAlbedo a = albedo_of(p, "vertex-colours");
  ASSERT_EQ(a.albedo.size(), 3u);
  EXPECT_EQ(a.albedo[0], Eigen::Vector3f(0.5f, 0.25f, 0.125f));
  EXPECT_EQ(a.albedo[1], Eigen::Vector3f(0.2f, 0.3f, 0.4f));
  const std::string o =
      write("f.obj", "v 0 0 0 0.5 0.25 0.125\nv 1 0 0 0.2 0.3 0.4\nv 0 1 0 1 0 1\nf 1 2 3\n");
  const VertexAlbedo b = albedo_of(o, "auto");
  ASSERT_EQ(b.albedo.size(), 3u);
  EXPECT_EQ(b.albedo[1], Eigen::Vector3f(0.2f, 0.3f, 0.4f));
  EXPECT_NE(b.description.find("linear"), std::string::npos) << b.description;
}

TEST_F(VertexAlbedoTest, ColoursFollowTheLoadersIndexMap) {
  // Vertex 1 is unreferenced: dropped, so mesh vertex 1 is file vertex 2.
  const std::string o = write("d.obj",
                              "v 0 0 0 0.1 0.1 0.1\nv 5 5 5 0.9 0.9 0.9\nv 1 0 0 0.2 0.2 0.2\n"
                              "v 0 1 0 0.3 0.3 0.3\nf 1 3 4\n");
  const VertexAlbedo a = albedo_of(o, "auto");
  ASSERT_EQ(a.albedo.size(), 3u);
  EXPECT_EQ(a.albedo[1], Eigen::Vector3f::Constant(0.2f));
  EXPECT_EQ(a.albedo[2], Eigen::Vector3f::Constant(0.3f));
}

TEST_F(VertexAlbedoTest, NoneAndAutoWithoutColourGiveNoAlbedo) {
  const std::string o = write("g.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_TRUE(albedo_of(o, "auto").albedo.empty());
  EXPECT_EQ(albedo_of(o, "auto").description, "none");
  const std::string p = write("c.ply", ply("uchar", "0 0 0 1 2 3\n1 0 0 1 2 3\n0 1 0 1 2 3\n"));
  EXPECT_TRUE(albedo_of(p, "none").albedo.empty());
}

TEST_F(VertexAlbedoTest, ConstantTextureSamplesToTheConstant) {
  write_exr(path("k.exr"), test::image_of(16, 8, [](int, int, int c) {
              return 0.25f * static_cast<float>(c + 1);
            }));
  const std::string o = square_obj("s.obj", -0.5f, 2.0f);  // wrapping too
  const VertexAlbedo a = albedo_of(o, "texture:" + path("k.exr"));
  ASSERT_EQ(a.albedo.size(), 4u);
  for (const Eigen::Vector3f& c : a.albedo)
    EXPECT_LT((c - Eigen::Vector3f(0.25f, 0.5f, 0.75f)).cwiseAbs().maxCoeff(), kConstantTexture);
  ASSERT_EQ(a.notes.size(), 1u);
  EXPECT_NE(a.notes[0].find("wrap"), std::string::npos) << a.notes[0];
}

TEST_F(VertexAlbedoTest, SrgbTexelsAreDecoded) {
  // 8-bit 128 is sRGB 0.502: linear 0.2158 (0.5 itself, not storable in 8 bits, is 0.214:
  // tests/core/colour_test.cpp).
  std::vector<std::uint8_t> rgb(3 * 4 * 4, 128);
  write_png_rgb8(path("h.png"), 4, 4, rgb);
  const VertexAlbedo a = albedo_of(square_obj("s.obj", 0, 1), "texture:" + path("h.png"));
  ASSERT_EQ(a.albedo.size(), 4u);
  for (const Eigen::Vector3f& c : a.albedo)
    EXPECT_NEAR(c.x(), srgb_to_linear(128.0 / 255.0), kConstantTexture);
  EXPECT_NE(a.description.find("sRGB"), std::string::npos);
}

TEST_F(VertexAlbedoTest, TextureFinerThanTheMeshIsAveragedNotPointSampled) {
  // A 64 x 64 checker of 4-texel squares; each corner of the square sits in a white square's
  // middle, where a point sample would read 1. The one-ring mean is the checker's mean, 1/2
  // (to the grid's sampling noise).
  constexpr float kMeanTolerance = 0.05f;
  write_exr(path("c.exr"), test::image_of(64, 64, [](int x, int y, int) {
              return ((x / 4 + y / 4) % 2) != 0 ? 0.0f : 1.0f;
            }));
  const float u0 = 2.0f / 64, u1 = 1.0f - 6.0f / 64;  // white texel centres
  const VertexAlbedo a = albedo_of(square_obj("s.obj", u0, u1), "texture:" + path("c.exr"));
  ASSERT_EQ(a.albedo.size(), 4u);
  for (const Eigen::Vector3f& c : a.albedo) EXPECT_NEAR(c.x(), 0.5f, kMeanTolerance);
  EXPECT_TRUE(a.notes.empty());
}

TEST_F(VertexAlbedoTest, AutoPicksTheObjMaterialsTexture) {
  write_exr(path("k.exr"), test::image_of(2, 2, [](int, int, int) { return 0.5f; }));
  write("m.mtl", "newmtl m\nKd 1 1 1\nmap_Kd k.exr\n");
  const VertexAlbedo a = albedo_of(square_obj("s.obj", 0, 1, "m.mtl"), "auto");
  ASSERT_EQ(a.albedo.size(), 4u);
  EXPECT_NEAR(a.albedo[0].x(), 0.5f, kConstantTexture);
  EXPECT_NE(a.description.find("k.exr"), std::string::npos) << a.description;
}

TEST_F(VertexAlbedoTest, BadInputNamesTheFile) {
  const std::string plain = write("g.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  test::expect_input_error([&] { albedo_of(plain, "vertex-colours"); }, plain, "no vertex colours");
  test::expect_input_error([&] { albedo_of(plain, "texture:" + path("none.png")); }, plain,
                           "texture coordinates");
  const std::string sq = square_obj("s.obj", 0, 1);
  test::expect_input_error([&] { albedo_of(sq, "texture:" + path("none.png")); }, path("none.png"),
                           "cannot open");
  const std::string text = write("t.png", "not an image at all");
  test::expect_input_error([&] { albedo_of(sq, "texture:" + text); }, text,
                           "not a PNG, JPEG or OpenEXR");
  const std::string partial = write("p.obj", "v 0 0 0 0.1 0.1 0.1\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  test::expect_input_error([&] { albedo_of(partial, "auto"); }, partial, "1 of the file's 3");
  const std::string range =
      write("r.obj", "v 0 0 0 0.1 0.1 0.1\nv 1 0 0 2 0 0\nv 0 1 0 0 0 0\nf 1 2 3\n");
  test::expect_input_error([&] { albedo_of(range, "auto"); }, range,
                           "vertex 1's colour is outside");
  const std::string nan = write("n.ply", binary_ply_with_nan_colour());
  test::expect_input_error([&] { albedo_of(nan, "auto"); }, nan, "vertex 0's colour is not finite");
  const std::string ints = write("i.ply", ply("int", "0 0 0 1 0 0\n1 0 0 0 0 0\n0 1 0 0 0 0\n"));
  test::expect_input_error([&] { albedo_of(ints, "auto"); }, ints, "type 'int'");
  test::expect_input_error([&] { parse_albedo_from("texture:"); }, "albedo_from", "texture:FILE");
  test::expect_input_error([&] { parse_albedo_from("colours"); }, "albedo_from", "vertex-colours");
}

}  // namespace
}  // namespace prt

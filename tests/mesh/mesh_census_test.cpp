// The census of a mesh file (host/mesh/mesh_census.h): counts from the bytes for each format,
// non-finite coordinates, malformed data as a fatal issue, and the text helpers.
#include "host/mesh/mesh_census.h"

#include <gtest/gtest.h>

#include <string>

namespace {

using prt::Census;
using prt::take_census;
using prt::ValidationReport;

TEST(MeshCensus, CountsObjAndOffRecordsAndNonFiniteCoordinates) {
  ValidationReport r;
  const Census obj = take_census(
      "# a quad and a triangle\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 nan\nf 1 2 3 4\nf 1 2 3\n", "obj",
      r);
  EXPECT_TRUE(obj.available);
  EXPECT_EQ(obj.vertices, 4u);
  EXPECT_EQ(obj.faces, 2u);
  EXPECT_EQ(obj.non_finite, 1u);
  EXPECT_FALSE(obj.first_non_finite.empty());
  ValidationReport r2;
  const Census off = take_census("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "off", r2);
  EXPECT_TRUE(off.available);
  EXPECT_EQ(off.vertices, 3u);
  EXPECT_EQ(off.faces, 1u);
  EXPECT_EQ(off.non_finite, 0u);
  EXPECT_FALSE(r2.has_fatal());
}

TEST(MeshCensus, MalformedDataIsFatalAndAnUnknownFormatHasNoCensus) {
  ValidationReport r;
  (void)take_census("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n",
                    "ply", r);
  EXPECT_TRUE(r.has_fatal());
  ValidationReport r2;
  const Census none = take_census("anything", "xyz", r2);
  EXPECT_FALSE(none.available);
  EXPECT_FALSE(r2.has_fatal());
}

TEST(MeshCensus, TriangleStripsAreNamedAsUnsupported) {
  ValidationReport r;
  (void)take_census(
      "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
      "property float z\nelement tristrips 1\nproperty list int int vertex_indices\n"
      "end_header\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n4 0 1 2 3\n",
      "ply", r);
  ASSERT_TRUE(r.has_fatal());
  EXPECT_NE(r.fatal_message().find("triangle strips"), std::string::npos) << r.fatal_message();
}

// Headers OpenMesh's readers cannot be given (found by fuzz_mesh_ply and fuzz_mesh_off; their
// inputs are in tests/fuzz/corpus): a PLY property before any element crashes OpenMesh's PLY
// reader, and a garbled OFF keyword ending in "OFF" sent the file to OpenMesh unchecked, whose
// reader then allocated gigabytes for a face count. Valid variants still pass.
TEST(MeshCensus, HeadersOpenMeshCannotReadAreRefusedFirst) {
  const auto fatal = [](const std::string& text, const char* ext) {
    ValidationReport r;
    (void)take_census(text, ext, r);
    return r.has_fatal() ? r.fatal_message() : std::string();
  };
  EXPECT_NE(fatal("ply\nformat ascii 1.0\nproperty list uchar int vertex_indices\nend_header\n"
                  "3 0 1 2\n",
                  "ply")
                .find("a property before any element"),
            std::string::npos);
  EXPECT_NE(fatal("ply\nformat ascii 1.0\nelemement face 2\nend_header\n", "ply")
                .find("'elemement' is not a PLY header keyword"),
            std::string::npos);
  EXPECT_NE(fatal("ply\nformat ascii 1.0\nelement vertex\nend_header\n", "ply")
                .find("an element needs a name and a count"),
            std::string::npos);
  EXPECT_NE(fatal("NOFFF\x8f"
                  "4OFF\n0 4 0\n",
                  "off")
                .find("[ST][C][N][4][n]OFF"),
            std::string::npos);
  EXPECT_NE(fatal("XOFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "off").find("OFF"),
            std::string::npos);
  EXPECT_NE(fatal("ply\nformat ascii 1.0\nlemment face 2\nend_header\n", "ply")
                .find("'lemment' is not a PLY header keyword"),
            std::string::npos);
  EXPECT_NE(fatal("ply\nformat binary_little_endian 1.0\nend_header\n6 0 0\n", "ply")
                .find("no element 'vertex'"),
            std::string::npos);
  EXPECT_EQ(fatal("ply\nformat ascii 1.0\ncomment c\nobj_info o\nelement vertex 1\nproperty "
                  "float x\nend_header\n1\n",
                  "ply"),
            "");
  // An OFF face's indices may be followed by a colour (1, 3 or 4 non-negative values) only: a
  // negative one made OpenMesh's reader allocate without bound.
  const std::string off4 = "OFF\n4 1 0\n1 1 1\n-1 -5 0\n-1 1 -1\n0 1 2\n";
  EXPECT_NE(fatal(off4 + "3 0 3 1 -1 -1\n", "off").find("other than a colour"), std::string::npos);
  EXPECT_NE(fatal(off4 + "3 0 3 1 1 1\n", "off").find("other than a colour"), std::string::npos);
  EXPECT_NE(fatal("ply\nformat binary_little_endian 66661.0\nelement vertex 0\nend_header\n", "ply")
                .find("is not 'format <encoding> 1.0'"),
            std::string::npos);
  EXPECT_NE(fatal(std::string("NOFF 0 0 \0\0obj7 1\n", 18), "off").find("vertex and face counts"),
            std::string::npos);
  EXPECT_EQ(fatal("OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "off"), "");
  EXPECT_EQ(fatal("OFF\n3 1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "off"), "");
  // A vertex line is all numbers, as many as the variant needs.
  EXPECT_NE(fatal("NOFF\n3 1 0\n0 0 0\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n", "off")
                .find("a vertex of NOFF is 6 numbers"),
            std::string::npos);
  EXPECT_NE(fatal("OFF\n3 1 0\n0 0 0 0.57-0.9\n1 0 0\n0 1 0\n3 0 1 2\n", "off")
                .find("a vertex of OFF is 3 numbers"),
            std::string::npos);
  EXPECT_EQ(fatal("NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n", "off"), "");
  EXPECT_EQ(
      fatal("STCOFF\n3 1 0\n0 0 0 0 0 1 0 0\n1 0 0 1 0 0 1 0\n0 1 0 0 1 0 0 1\n3 0 1 2\n", "off"),
      "");
  for (const char* colour : {"", " 2", " 255 0 0", " 0.5 0.5 0.5 1"})
    EXPECT_EQ(fatal(off4 + "3 0 3 1" + colour + "\n", "off"), "") << colour;
  for (const char* keyword : {"OFF", "COFF", "4OFF", "nOFF", "CN4nOFF"})
    EXPECT_EQ(fatal(std::string(keyword) + "\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "off"), "")
        << keyword;
}

TEST(MeshCensus, TextHelpers) {
  EXPECT_EQ(prt::lower("ObJ"), "obj");
  EXPECT_EQ(prt::trim(" \t x y \r\n"), "x y");
  EXPECT_EQ(prt::plural(1, "vertex", "vertices"), "1 vertex");
  EXPECT_EQ(prt::plural(3, "vertex", "vertices"), "3 vertices");
}

}  // namespace

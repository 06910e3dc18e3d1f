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
  // A COFF face's indices may be followed by a colour (1, 3 or 4 non-negative values) only: a
  // negative one made OpenMesh's reader allocate without bound.
  const std::string off4 = "COFF\n4 1 0\n1 1 1\n-1 -5 0\n-1 1 -1\n0 1 2\n";
  EXPECT_NE(fatal(off4 + "3 0 3 1 -1 -1\n", "off").find("other than a colour"), std::string::npos);
  EXPECT_NE(fatal(off4 + "3 0 3 1 1 1\n", "off").find("other than a colour"), std::string::npos);
  EXPECT_NE(fatal("ply\nformat binary_little_endian 66661.0\nelement vertex 0\nend_header\n", "ply")
                .find("is not 'format <encoding> 1.0'"),
            std::string::npos);
  EXPECT_NE(fatal(std::string("NOFF 0 0 \0\0obj7 1\n", 18), "off").find("vertex and face counts"),
            std::string::npos);
  // OpenMesh skips the rest of the keyword line and always reads three counts (so these two
  // files, once accepted here, were misread: OffKeywordLineHoldsOnlyTheKeyword).
  EXPECT_NE(fatal("OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "off"), "");
  EXPECT_NE(fatal("OFF\n3 1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "off"), "");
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

// The findings of a 20-minute fuzzing campaign (inputs in tests/fuzz/corpus), one test each.
std::string fatal_of(const std::string& text, const char* ext) {
  ValidationReport r;
  (void)take_census(text, ext, r);
  return r.has_fatal() ? r.fatal_message() : std::string();
}

const std::string kPlyVertices =
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
    "property float z\n";

// A list's count has an integer type: a float one sent lengths such as 3e29 into the census's
// walk, whose conversion to a count was undefined (UBSan; 8 inputs of fuzz_mesh_ply). In ASCII a
// count or index is a whole number in its type's range, and every value a whole word that is a
// number (OpenMesh's stream reading stops or goes out of step on "3.5" or "0x").
TEST(MeshCensus, PlyListCountsAreIntegersAndAsciiValuesNumbersOfTheirType) {
  const std::string face = "element face 1\nproperty list ";
  EXPECT_NE(fatal_of(kPlyVertices + face + "float int vertex_indices\nend_header\n0 0 0\n1 0 0\n"
                                           "0 1 0\n3 0 1 2\n",
                     "ply")
                .find("the count type of list 'vertex_indices' is not an integer type"),
            std::string::npos);
  std::string binary =
      "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n"
      "element face 1\nproperty list double int vertex_indices\nend_header\n";
  binary += std::string("\0\0\0\0\0\0\xf0\x7f", 8);  // a length of infinity
  EXPECT_NE(fatal_of(binary, "ply").find("is not an integer type"), std::string::npos);
  const std::string body = "end_header\n0 0 0\n1 0 0\n0 1 0\n";
  for (const char* bad : {"3.5 0 1 2", "1e30 0 1 2", "256 0 1 2", "-1 0 1 2", "3 0 1.5 2"})
    EXPECT_NE(fatal_of(kPlyVertices + face + "uchar int vertex_indices\n" + body + bad + "\n", "ply")
                  .find("not a number of the property's type"),
              std::string::npos)
        << bad;
  EXPECT_NE(fatal_of(kPlyVertices + "end_header\n0 0 0\n1 0x 0\n0 1 0\n", "ply")
                .find("not a number of the property's type"),
            std::string::npos);
  for (const char* count_type : {"uchar", "uint8", "uint16", "int"})
    EXPECT_EQ(fatal_of(kPlyVertices + face + count_type + " int vertex_indices\n" + body +
                           "3 0 1 +2\n",
                       "ply"),
              "")
        << count_type;
}

// OpenMesh reads the PLY header as a stream of words: a line with a word too many (after a
// '\r' or '\v' inside it, say) made it take end_header for a property's name, read on into the
// data and loop at the end of the file, logging (3 timeouts and out-of-memory errors of
// fuzz_mesh_ply). Every header line is its statement, exactly.
TEST(MeshCensus, PlyHeaderLinesAreExactStatements) {
  const std::string rest = "end_header\n0 0 0\n1 0 0\n0 1 0\n";
  EXPECT_NE(fatal_of("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\rproperty "
                     "vertex_indices\nproperty float y\nproperty float z\n" +
                         rest,
                     "ply")
                .find("a property line is 'property <type> <name>'"),
            std::string::npos);
  EXPECT_NE(fatal_of(kPlyVertices + "property int16 w\velement face int vertex_indices\n" + rest,
                     "ply")
                .find("a property line is"),
            std::string::npos);
  EXPECT_NE(fatal_of(kPlyVertices + "element face 0 list\n" + rest, "ply")
                .find("an element needs a name and a count, and nothing more"),
            std::string::npos);
  EXPECT_NE(fatal_of(kPlyVertices + "end_header 0 0 0\n1 0 0\n0 1 0\n", "ply")
                .find("end_header is a line of its own"),
            std::string::npos);
  EXPECT_NE(fatal_of(kPlyVertices + "obj_info made by element 7\n" + rest, "ply")
                .find("an obj_info line holds a header keyword"),
            std::string::npos);
  EXPECT_EQ(fatal_of("ply\r\nformat ascii 1.0\r\nobj_info num_cols 3\r\nelement vertex 3\r\n"
                     "property float x\r\nproperty float y\r\nproperty float z\r\ncomment a "
                     "property x\r\nend_header\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n",
                     "ply"),
            "");
}

// Counts OpenMesh can hold: it reads an element's count into 32 bits (looping forever on more),
// and makes a vertex or face of every record. A vertex element of 55555555555 records of no
// properties kept the census's own walk looping (a timeout of fuzz_mesh_ply); records of no
// properties of another element are nothing to walk.
TEST(MeshCensus, PlyElementCountsAreWhatOpenMeshCanHold) {
  const std::string ascii = "ply\nformat ascii 1.0\n";
  EXPECT_NE(fatal_of(ascii + "element vertex 55555555555\nproperty float x\nend_header\n0\n", "ply")
                .find("bad element count (a whole number from 0 to 4294967295)"),
            std::string::npos);
  EXPECT_NE(fatal_of(ascii + "element vertex 4294967295\nend_header\n", "ply")
                .find("element 'vertex' declares 4294967295 records but no properties"),
            std::string::npos);
  EXPECT_NE(fatal_of(kPlyVertices + "element face 4000000000\nend_header\n0 0 0\n1 0 0\n0 1 0\n",
                     "ply")
                .find("element 'face' declares 4000000000 records but no properties"),
            std::string::npos);
  EXPECT_EQ(fatal_of(kPlyVertices + "element material 4294967295\nelement face 0\nend_header\n"
                                    "0 0 0\n1 0 0\n0 1 0\n",
                     "ply"),
            "");
}

// OpenMesh looks for binary PLY data 12 bytes past the last word before end_header (14 after
// a CRLF): a comment line, a trailing blank or a blank line there had it read the data a byte
// or more out of step (found while studying the findings above; no fuzzing input).
TEST(MeshCensus, PlyBinaryDataStartsWhereOpenMeshLooksForIt) {
  const auto file = [](const std::string& before_end, const std::string& end,
                       const std::string& newline = "\n") {
    std::string header = "ply" + newline + "format binary_little_endian 1.0" + newline +
                         "element vertex 1" + newline + "property float x" + newline +
                         "property float y" + newline + "property float z" + before_end + end;
    return header + std::string(12, '\0');
  };
  for (const char* before : {"\ncomment last", " ", "\n"})
    EXPECT_NE(fatal_of(file(before, "\nend_header\n"), "ply").find("in binary PLY, end_header"),
              std::string::npos)
        << before;
  EXPECT_NE(fatal_of(file("", "\nend_header \n"), "ply").find("in binary PLY"), std::string::npos);
  EXPECT_NE(fatal_of(file("", "\nend_header\r\n"), "ply").find("in binary PLY"), std::string::npos);
  EXPECT_EQ(fatal_of(file("", "\nend_header\n"), "ply"), "");
  EXPECT_EQ(fatal_of(file("\ncomment last\n", "\nend_header\n"), "ply"), "");
  EXPECT_EQ(fatal_of(file("", "\r\nend_header\r\n", "\r\n"), "ply"), "");
}

// OpenMesh's OFF reader skips the rest of the keyword line and reads three counts from the
// next: counts on the keyword line (after a '\v' or '\f', say) were checked here while OpenMesh
// read a face count of 4444444444444444 from the next line (2 out-of-memory errors of
// fuzz_mesh_off). The keyword line is the keyword, or the keyword and BINARY.
TEST(MeshCensus, OffKeywordLineHoldsOnlyTheKeyword) {
  const std::string data = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  EXPECT_NE(fatal_of("NOFF\v3 1 0\n" + data, "off")
                .find("the OFF keyword line holds more than 'NOFF' (or 'NOFF BINARY')"),
            std::string::npos);
  EXPECT_NE(fatal_of("NOFF\f\f0\f0\f\n4 4444444444444444 0\n", "off").find("keyword line"),
            std::string::npos);
  EXPECT_NE(fatal_of("OFF\n3 1\n" + data, "off").find("a line 'nv nf ne'"), std::string::npos);
  EXPECT_EQ(fatal_of("OFF\n3 1 0\n" + data, "off"), "");
  EXPECT_EQ(fatal_of("OFF\r\n\n3 1 0\r\n\n0 0 0\r\n1 0 0\r\n0 1 0\r\n\n3 0 1 2\r\n", "off"), "");
}

// OpenMesh takes an OFF file for binary when BINARY follows the keyword and one blank: a BINARY
// elsewhere on the keyword line had the census leave the file alone as binary while OpenMesh
// read it as text, and allocated without bound (an out-of-memory error of fuzz_mesh_off).
TEST(MeshCensus, OffIsBinaryOnlyAsOpenMeshSeesIt) {
  EXPECT_NE(fatal_of("NOFF  NO\tBINARY\n0 1 0\n3 0 1 2\n", "off").find("keyword line"),
            std::string::npos);
  EXPECT_NE(fatal_of("OFF  BINARY\n0 1 0\n", "off").find("keyword line"), std::string::npos);
  // Binary OFF itself is refused: OpenMesh's binary reader does not check its counts.
  for (const char* keyword : {"OFF BINARY", "NOFF\tBINARY"}) {
    ValidationReport r;
    const Census c = take_census(std::string(keyword) + "\n\x03\0\0\0", "off", r);
    EXPECT_FALSE(c.available) << keyword;
    ASSERT_TRUE(r.has_fatal()) << keyword;
    EXPECT_NE(r.fatal_message().find("binary OFF"), std::string::npos) << r.fatal_message();
    EXPECT_NE(r.fatal_message().find("convert the file to ASCII OFF"), std::string::npos);
  }
}

// Without a colour variant (C), OpenMesh's reader reads what follows a face's indices as the
// next face: "-0+577350259" made a face of 577350259 vertices (2 out-of-memory errors of
// fuzz_mesh_off). A COFF face's colour is whole numbers.
TEST(MeshCensus, OffFaceHasNothingAfterItsIndicesButAColourOfACVariant) {
  const std::string vertices = "3 2 0\n0 0 0\n1 0 0\n0 1 0\n";
  EXPECT_NE(fatal_of("NOFF\n0 4 0\n1 1 1 -0+577350259\n1 1\n1 1\n1 1\n", "off")
                .find("face 0 has something after its indices, which OpenMesh reads as the next "
                      "face"),
            std::string::npos);
  EXPECT_NE(fatal_of("OFF\n" + vertices + "3 0 1 2 255 0 0\n3 2 1 0\n", "off")
                .find("a face colour needs a C variant"),
            std::string::npos);
  EXPECT_NE(fatal_of("COFF\n" + vertices + "3 0 1 2 1 -0+5 1\n3 2 1 0\n", "off")
                .find("other than a colour"),
            std::string::npos);
  EXPECT_EQ(fatal_of("COFF\n" + vertices + "3 0 1 2 255 0 0\n3 2 1 0 0.5 0.5 0.5 1\n", "off"), "");
  EXPECT_EQ(fatal_of("OFF\n" + vertices + "3 0 1 2\n3 2 1 0\n", "off"), "");
}

// OpenMesh's OFF reader does not skip comment lines: reading one as a number fails its stream,
// after which it went on with stale counts (a comment before the counts: a face count from
// uninitialised memory; among 5000 vertices: 5000 indices a face, without bound).
TEST(MeshCensus, OffDataHasNoCommentLines) {
  const std::string data = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  EXPECT_NE(fatal_of("OFF\n# made by hand\n3 1 0\n" + data, "off")
                .find("line 2: a comment line inside OFF data"),
            std::string::npos);
  EXPECT_NE(fatal_of("OFF\n3 1 0\n0 0 0\n#\n1 0 0\n0 1 0\n3 0 1 2\n", "off")
                .find("line 4: a comment line inside OFF data"),
            std::string::npos);
  EXPECT_EQ(fatal_of("OFF\n\n3 1 0\n\n" + data, "off"), "");
}

TEST(MeshCensus, TextHelpers) {
  EXPECT_EQ(prt::lower("ObJ"), "obj");
  EXPECT_EQ(prt::trim(" \t x y \r\n"), "x y");
  EXPECT_EQ(prt::plural(1, "vertex", "vertices"), "1 vertex");
  EXPECT_EQ(prt::plural(3, "vertex", "vertices"), "3 vertices");
}

}  // namespace

// read_vertex_rays: one count per vertex, bad tokens and counts named, reading bounded by the
// mesh's vertex count.
#include "host/io/vertex_rays.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "host/core/error.h"
#include "tests/test_support.h"

namespace {

class VertexRaysTest : public prt::test::TempDirTest {
 protected:
  VertexRaysTest() : TempDirTest("prt-vertex-rays") {}

  // The message read_vertex_rays throws for `text` and `vertices`, or "" when it reads.
  std::string error(const std::string& text, std::size_t vertices) {
    const std::string p = path("counts.txt");
    prt::test::write_bytes(p, text);
    try {
      prt::read_vertex_rays(p, vertices);
    } catch (const prt::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
      return e.what();
    }
    return "";
  }
};

TEST_F(VertexRaysTest, ReadsOneCountPerVertex) {
  const std::string p = path("counts.txt");
  prt::test::write_bytes(p, "64\n 128\t1\n16777216\n");
  EXPECT_EQ(prt::read_vertex_rays(p, 4), (std::vector<int>{64, 128, 1, 16777216}));
}

TEST_F(VertexRaysTest, BadTokensAndCountsAreNamed) {
  EXPECT_NE(error("64 sixty-four", 2).find("entry 1 ('sixty-four')"), std::string::npos);
  EXPECT_NE(error("64 0", 2).find("entry 1 ('0')"), std::string::npos);
  EXPECT_NE(error("16777217", 1).find("not a ray count in [1, 16777216]"), std::string::npos);
  EXPECT_NE(error("99999999999999999999999", 1).find("entry 0"), std::string::npos);
  EXPECT_NE(error("12abc", 1).find("entry 0"), std::string::npos);
  EXPECT_NE(error("64 64", 3).find("has 2 ray counts for a mesh of 3 vertices"), std::string::npos);
  EXPECT_NE(error("", 1).find("has 0 ray counts"), std::string::npos);
  // A long token is shortened in the message.
  const std::string m = error(std::string(10000, 'x'), 1);
  EXPECT_LT(m.size(), 400u) << m;
}

TEST_F(VertexRaysTest, ReadingStopsPastTheVertexCount) {
  // A file far longer than the mesh: refused after vertices + 1 tokens, so the tail (here a bad
  // token) is never read.
  std::string text;
  for (int i = 0; i < 1000; ++i) text += "64 ";
  text += "bad";
  EXPECT_NE(error(text, 3).find("has more than 3 ray counts for a mesh of 3 vertices"),
            std::string::npos);
}

}  // namespace

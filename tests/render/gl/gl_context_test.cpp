// A real OpenGL 3.3 core context (Mesa under Xvfb in CI). No display is a failure, not a skip.
#include "render/gl/gl_context.h"

#include <epoxy/gl.h>
#include <gtest/gtest.h>

#include <array>
#include <vector>

namespace {

TEST(GlContext, Creates33CoreContext) {
  prt::gl::Context context;
  const auto& info = context.info();
  EXPECT_TRUE(info.major > 3 || (info.major == 3 && info.minor >= 3)) << info.version;
  EXPECT_TRUE(info.core_profile) << info.version;
  EXPECT_FALSE(info.renderer.empty());
  std::printf("GL %d.%d core: %s | %s | GLSL %s\n", info.major, info.minor, info.renderer.c_str(),
              info.vendor.c_str(), info.glsl.c_str());
}

// Draws nothing but a clear into an offscreen float framebuffer and reads it back: proves the
// core-profile entry points load (through epoxy) and that read-back returns what the GPU wrote.
TEST(GlContext, OffscreenClearReadsBack) {
  prt::gl::Context context;
  constexpr int kSize = 16;
  GLuint fbo = 0, colour = 0;
  glGenFramebuffers(1, &fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glGenRenderbuffers(1, &colour);
  glBindRenderbuffer(GL_RENDERBUFFER, colour);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA32F, kSize, kSize);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour);
  ASSERT_EQ(glCheckFramebufferStatus(GL_FRAMEBUFFER), static_cast<GLenum>(GL_FRAMEBUFFER_COMPLETE));

  // Values that are exact in binary floating point, so a float target reads back exactly.
  const std::array<float, 4> clear = {0.25f, 0.5f, 0.75f, 1.0f};
  glViewport(0, 0, kSize, kSize);
  glClearColor(clear[0], clear[1], clear[2], clear[3]);
  glClear(GL_COLOR_BUFFER_BIT);
  std::vector<float> pixels(4 * kSize * kSize, -1.0f);
  glReadPixels(0, 0, kSize, kSize, GL_RGBA, GL_FLOAT, pixels.data());
  ASSERT_EQ(glGetError(), static_cast<GLenum>(GL_NO_ERROR));
  for (int i = 0; i < kSize * kSize; ++i)
    for (int c = 0; c < 4; ++c) ASSERT_EQ(pixels[4 * i + c], clear[c]) << "pixel " << i;

  glDeleteRenderbuffers(1, &colour);
  glDeleteFramebuffers(1, &fbo);
}

}  // namespace

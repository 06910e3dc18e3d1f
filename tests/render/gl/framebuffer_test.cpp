// Tests of render/gl/framebuffer.h on a real GL 3.3 context (Mesa under Xvfb in CI): both kinds
// of colour attachment are complete, hold what is drawn (a clear) at their size, and bad sizes
// are refused naming the owner.
#include "render/gl/framebuffer.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "render/gl/gl_context.h"

namespace {

using prt::gl::Framebuffer;

std::vector<float> cleared_pixels(const Framebuffer& fb) {
  fb.bind();
  glClearColor(0.25f, 0.5f, 0.75f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT);
  std::vector<float> rgb(3 * static_cast<std::size_t>(fb.width()) *
                         static_cast<std::size_t>(fb.height()));
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, fb.width(), fb.height(), GL_RGB, GL_FLOAT, rgb.data());
  EXPECT_EQ(glGetError(), static_cast<GLenum>(GL_NO_ERROR));
  return rgb;
}

TEST(Framebuffer, TextureAndRenderbufferTargetsHoldWhatIsDrawn) {
  prt::gl::Context context;
  const Framebuffer tex("test", 7, 5, GL_RGBA32F, Framebuffer::Colour::Texture, true);
  const Framebuffer rb("test", 3, 4, GL_RGBA8, Framebuffer::Colour::Renderbuffer, false);
  for (const Framebuffer* fb : {&tex, &rb}) {
    EXPECT_NE(fb->id(), 0u);
    EXPECT_NE(fb->colour(), 0u);
    fb->bind();
    GLint viewport[4] = {};
    glGetIntegerv(GL_VIEWPORT, viewport);
    EXPECT_EQ(viewport[2], fb->width());
    EXPECT_EQ(viewport[3], fb->height());
    const std::vector<float> px = cleared_pixels(*fb);
    ASSERT_EQ(px.size(), 3u * static_cast<std::size_t>(fb->width() * fb->height()));
    // RGBA8 rounds 0.25, 0.5, 0.75 to the nearest 1/255.
    for (std::size_t i = 0; i < px.size(); i += 3) {
      EXPECT_NEAR(px[i], 0.25f, 1.0f / 255);
      EXPECT_NEAR(px[i + 1], 0.5f, 1.0f / 255);
      EXPECT_NEAR(px[i + 2], 0.75f, 1.0f / 255);
    }
  }
  EXPECT_TRUE(glIsTexture(tex.colour()));
  EXPECT_TRUE(glIsRenderbuffer(rb.colour()));
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
}

TEST(Framebuffer, NonPositiveSizesAreRefusedNamingTheOwner) {
  prt::gl::Context context;
  for (auto [w, h] : {std::pair{0, 4}, std::pair{4, -1}}) {
    try {
      Framebuffer fb("MyTarget", w, h, GL_RGBA8, Framebuffer::Colour::Renderbuffer, false);
      ADD_FAILURE() << "no error for " << w << " x " << h;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("MyTarget: size"), std::string::npos) << e.what();
    }
  }
}

}  // namespace

// The screen side of a frame (docs/render.md): the environment drawn as a background, the
// present pass that turns the linear float image into display colours (exposure, sRGB; the
// formulas of render/cpu/tonemap.h), an 8-bit offscreen target for PNG output, and GPU timers.
// Needs a current OpenGL 3.3 core context (render/gl/gl_context.h); objects must be destroyed
// while it is still current. GL failures throw std::runtime_error.
#pragma once

#include <epoxy/gl.h>

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "host/core/image.h"
#include "render/cpu/tonemap.h"
#include "render/gl/framebuffer.h"

namespace prt::gl {

// The environment map as a background: per pixel the world direction d through the pixel
// centre (from the inverse view-projection), shown as the map's radiance at env_from_world * d
// (env_from_world = Q^T of host/lighting/environment.h), bilinear in the equirect map (GL_REPEAT in u,
// clamp in v), times `scale`. Drawn as a full-screen triangle at depth 1 (the far plane) with
// depth test GL_LEQUAL and depth writes off, so it fills exactly the pixels no surface covered;
// blending off. Leaves depth test enabled with GL_LESS and depth writes on.
class Background {
 public:
  explicit Background(const Image& equirect);  // std::invalid_argument for an empty image
  ~Background();
  Background(const Background&) = delete;
  Background& operator=(const Background&) = delete;

  void draw(const Eigen::Matrix4f& view_projection, const Eigen::Matrix3f& env_from_world,
            float scale = 1.0f);

 private:
  GLuint program_ = 0, vao_ = 0, texture_ = 0;
};

// Draws a GL_TEXTURE_2D float image (e.g. OffscreenTarget::colour_texture()) into the bound
// framebuffer's viewport as display colours: srgb_encode(clamp(x 2^exposure_ev, 0, 1)) in the
// shader (the bound target is a plain RGBA8 or the default framebuffer: no GL_FRAMEBUFFER_SRGB).
// Pixel (i, j) of the source lands on pixel (i, j) of a viewport of the same size (nearest).
// Depth test and blending off while drawing; both left disabled.
class Presenter {
 public:
  Presenter();
  ~Presenter();
  Presenter(const Presenter&) = delete;
  Presenter& operator=(const Presenter&) = delete;

  void present(GLuint source_texture, float exposure_ev);

 private:
  GLuint program_ = 0, vao_ = 0;
};

// An RGBA8 framebuffer (no depth) of width x height, the present pass's target for PNG output.
class Rgb8Target {
 public:
  Rgb8Target(int width, int height);  // std::runtime_error when not positive or incomplete
  Rgb8Target(const Rgb8Target&) = delete;
  Rgb8Target& operator=(const Rgb8Target&) = delete;

  void bind() const;  // binds and sets the viewport
  // The image, row 0 at the top (flipped from GL's bottom-up order).
  render::Rgb8Image read() const;
  int width() const { return fb_.width(); }
  int height() const { return fb_.height(); }
  GLuint framebuffer() const { return fb_.id(); }

 private:
  Framebuffer fb_;
};

// GPU time of the commands between begin() and end(), from GL_TIME_ELAPSED queries (core in
// GL 3.3). elapsed_ms() waits for the result. Not nestable (one GL_TIME_ELAPSED query at a time).
class GpuTimer {
 public:
  GpuTimer();
  ~GpuTimer();
  GpuTimer(const GpuTimer&) = delete;
  GpuTimer& operator=(const GpuTimer&) = delete;
  void begin();
  void end();
  double elapsed_ms();  // of the last begin/end pair; 0 before the first

 private:
  GLuint query_ = 0;
  bool pending_ = false;
  double last_ms_ = 0;
};

}  // namespace prt::gl

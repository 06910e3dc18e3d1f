// Tests for render/gl/display.h with a real OpenGL 3.3 core context (Mesa under Xvfb in CI; no
// display is a failure, never a skip): the present pass against render/cpu/tonemap.h's CPU
// encoding, the background against a CPU bilinear lookup of the map in the equirect convention
// of host/core/sh_projection.h, the background's depth behaviour and GL state, the 8-bit target's
// row order, and the GPU timer.
#include "render/gl/display.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "host/core/sh_projection.h"
#include "render/gl/gl_context.h"
#include "render/gl/gl_renderer.h"
#include "render/cpu/tonemap.h"

namespace {

// |present pass byte - to_srgb8 byte|: the shader evaluates the same float formula, but a GPU's
// pow (llvmpipe: exp2(log2)) differs from libm's in the last bits, which can move a value that
// lies within ~1e-6 of a half-integer code boundary by one code.
constexpr int kPresentTolerance = 1;
// And most bytes must agree exactly: a different curve (gamma 2.2, no linear segment, missing
// clamp) moves far more than a few percent of a ramp by one code or more.
constexpr double kPresentMinExactFraction = 0.97;

// |GPU background - CPU bilinear sample| <= kBilinearTolerance x scale x (largest texel
// value): GPUs may quantise the bilinear fraction to 8 bits (D3D10-class hardware; llvmpipe
// uses float weights), an error of at most 2^-9 of the texel range; the float direction (from
// the float inverse view-projection) moves (u, v) by ~1e-6 texel. Any convention error (v
// flipped, u mirrored or offset by half a texel) makes errors of order 0.1 with random texels.
constexpr double kBilinearTolerance = 1.0 / 256.0;

// A 24-bit depth buffer stores round(z (2^24 - 1)): a depth comes back within 2^-24.
constexpr float kDepthTolerance = 1.0f / 16777216.0f;

// A float RGB image as a GL_RGBA32F texture (rows in GL order, bottom first), linear filtering
// on purpose: the present pass must fetch texels, not filter.
GLuint make_float_texture(int width, int height, const std::vector<float>& rgb) {
  std::vector<float> rgba(4 * static_cast<std::size_t>(width * height), 1.0f);
  for (std::size_t p = 0; p < static_cast<std::size_t>(width * height); ++p)
    for (std::size_t c = 0; c < 3; ++c) rgba[4 * p + c] = rgb[3 * p + c];
  GLuint texture = 0;
  glGenTextures(1, &texture);
  glBindTexture(GL_TEXTURE_2D, texture);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, width, height, 0, GL_RGBA, GL_FLOAT, rgba.data());
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glBindTexture(GL_TEXTURE_2D, 0);
  return texture;
}

prt::Image random_map(int width, int height, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  prt::Image map;
  map.width = width;
  map.height = height;
  map.rgb.resize(3 * static_cast<std::size_t>(width * height));
  for (float& x : map.rgb) x = u(rng);
  return map;
}

// Bilinear lookup at (u, v) with GL's conventions: texel centres at (i + 1/2) / W, repeat in u,
// clamp to edge in v; row 0 of the image is v = 0.
Eigen::Vector3d bilinear(const prt::Image& map, double u, double v) {
  const double x = u * map.width - 0.5, y = v * map.height - 0.5;
  const double x0 = std::floor(x), y0 = std::floor(y);
  const double fx = x - x0, fy = y - y0;
  const auto wrap = [&](double i) {
    const int w = map.width;
    return ((static_cast<int>(i) % w) + w) % w;
  };
  const auto clamp_row = [&](double j) {
    return std::clamp(static_cast<int>(j), 0, map.height - 1);
  };
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  for (int dy = 0; dy < 2; ++dy)
    for (int dx = 0; dx < 2; ++dx) {
      const double weight = (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy);
      const float* p = map.pixel(wrap(x0 + dx), clamp_row(y0 + dy));
      out += weight * Eigen::Vector3d(p[0], p[1], p[2]);
    }
  return out;
}

// The world direction through the centre of pixel (i, j) (j counted from the bottom, as GL).
Eigen::Vector3d pixel_direction(const Eigen::Matrix4d& clip_to_world, int i, int j, int width,
                                int height) {
  const double x = (i + 0.5) / width * 2 - 1, y = (j + 0.5) / height * 2 - 1;
  const Eigen::Vector4d n = clip_to_world * Eigen::Vector4d(x, y, -1, 1);
  const Eigen::Vector4d f = clip_to_world * Eigen::Vector4d(x, y, 1, 1);
  return f.head<3>() / f.w() - n.head<3>() / n.w();
}

struct Camera {
  Eigen::Matrix4f view_projection;
  Eigen::Matrix3f env_from_world;
};

Camera test_camera(float aspect) {
  Camera c;
  c.view_projection =
      prt::gl::perspective(1.3f, aspect, 0.1f, 100.0f) *
      prt::gl::look_at(Eigen::Vector3f(0.5f, -1.0f, 0.3f), Eigen::Vector3f(0.0f, 0.0f, 0.6f),
                       Eigen::Vector3f(0.0f, 0.0f, 1.0f));
  c.env_from_world =
      Eigen::AngleAxisf(0.9f, Eigen::Vector3f(0.3f, -1.0f, 0.5f).normalized()).toRotationMatrix();
  return c;
}

GLuint constant_triangle_program() {
  const GLuint vs = prt::gl::compile_shader(GL_VERTEX_SHADER, R"glsl(#version 330 core
void main() {
  vec2 p[3] = vec2[3](vec2(-0.7, -0.8), vec2(0.6, -0.5), vec2(-0.2, 0.7));
  gl_Position = vec4(p[gl_VertexID], 0.25, 1.0);
}
)glsl",
                                            "test triangle vertex");
  const GLuint fs = prt::gl::compile_shader(GL_FRAGMENT_SHADER, R"glsl(#version 330 core
out vec4 f_colour;
void main() { f_colour = vec4(-1.0, -2.0, -3.0, 1.0); }
)glsl",
                                            "test triangle fragment");
  const GLuint program = prt::gl::link_program({vs, fs}, {}, "test triangle");
  glDeleteShader(vs);
  glDeleteShader(fs);
  return program;
}

void draw_constant_triangle(GLuint program) {
  GLuint vao = 0;
  glGenVertexArrays(1, &vao);
  glBindVertexArray(vao);
  glUseProgram(program);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glUseProgram(0);
  glBindVertexArray(0);
  glDeleteVertexArrays(1, &vao);
}

std::vector<float> read_depth(const prt::gl::OffscreenTarget& target) {
  glBindFramebuffer(GL_FRAMEBUFFER, target.framebuffer());
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  std::vector<float> depth(static_cast<std::size_t>(target.width() * target.height()), -1.0f);
  glReadPixels(0, 0, target.width(), target.height(), GL_DEPTH_COMPONENT, GL_FLOAT, depth.data());
  return depth;
}

GLint get_int(GLenum name) {
  GLint value = 0;
  glGetIntegerv(name, &value);
  return value;
}

TEST(Display, PresenterMatchesToSrgb8) {
  prt::gl::Context context;
  constexpr int kWidth = 256, kHeight = 6;
  // A ramp over [0, 1.6) in every row, each channel offset, plus special values in row 0.
  std::vector<float> rgb(3 * kWidth * kHeight);
  for (int j = 0; j < kHeight; ++j)
    for (int i = 0; i < kWidth; ++i)
      for (int c = 0; c < 3; ++c)
        rgb[3 * static_cast<std::size_t>(j * kWidth + i) + static_cast<std::size_t>(c)] =
            1.6f * static_cast<float>((i + j * kWidth) * 3 + c) / (3.0f * kWidth * kHeight);
  const float specials[] = {-1.0f,
                            0.0031308f,
                            0.0031309f,
                            1.0f,
                            1e30f,
                            std::numeric_limits<float>::infinity(),
                            -std::numeric_limits<float>::infinity(),
                            std::numeric_limits<float>::quiet_NaN()};
  for (std::size_t k = 0; k < std::size(specials); ++k) rgb[k] = specials[k];
  const GLuint source = make_float_texture(kWidth, kHeight, rgb);
  prt::gl::Presenter presenter;
  prt::gl::Rgb8Target target(kWidth, kHeight);
  for (float ev : {0.0f, -2.0f, 1.0f, 2.5f}) {
    target.bind();
    glClearColor(0.5f, 0.5f, 0.5f, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    glEnable(GL_BLEND);  // the pass must switch these off itself
    glEnable(GL_DEPTH_TEST);
    presenter.present(source, ev);
    EXPECT_FALSE(glIsEnabled(GL_BLEND));
    EXPECT_FALSE(glIsEnabled(GL_DEPTH_TEST));
    const prt::render::Rgb8Image gpu = target.read();  // top row first
    // The CPU reference in the same order: texture row 0 is GL's bottom row.
    prt::render::Rgb8Image cpu{kWidth, kHeight, prt::render::to_srgb8(rgb, ev)};
    cpu = prt::render::flip_rows(cpu);
    ASSERT_EQ(gpu.rgb.size(), cpu.rgb.size());
    std::size_t exact = 0;
    int worst = 0;
    for (std::size_t k = 0; k < gpu.rgb.size(); ++k) {
      const int d = std::abs(int(gpu.rgb[k]) - int(cpu.rgb[k]));
      worst = std::max(worst, d);
      exact += d == 0;
      ASSERT_LE(d, kPresentTolerance) << "exposure " << ev << " byte " << k << " (pixel "
                                      << (k / 3) % kWidth << ", row from top " << k / 3 / kWidth
                                      << "): gpu " << int(gpu.rgb[k]) << " cpu " << int(cpu.rgb[k]);
    }
    // The special values (bottom row, first 8 bytes) exactly: NaN -> 0, +inf -> 255, ...
    const std::size_t bottom = 3 * static_cast<std::size_t>((kHeight - 1) * kWidth);
    for (std::size_t k = 0; k < std::size(specials); ++k)
      EXPECT_EQ(int(gpu.rgb[bottom + k]), int(cpu.rgb[bottom + k])) << "special value " << k;
    const double fraction = double(exact) / double(gpu.rgb.size());
    std::printf("exposure %+.1f EV: %.4f of bytes exact, worst difference %d\n", ev, fraction,
                worst);
    EXPECT_GE(fraction, kPresentMinExactFraction);
  }
  glDeleteTextures(1, &source);
  EXPECT_EQ(glGetError(), static_cast<GLenum>(GL_NO_ERROR));
}

TEST(Display, BackgroundMatchesBilinearSample) {
  prt::gl::Context context;
  const prt::Image map = random_map(16, 8, 3);
  constexpr int kWidth = 48, kHeight = 32;
  const Camera camera = test_camera(float(kWidth) / float(kHeight));
  constexpr float kScale = 1.5f;
  prt::gl::Background background(map);
  prt::gl::OffscreenTarget target(kWidth, kHeight);
  target.clear();
  background.draw(camera.view_projection, camera.env_from_world, kScale);
  const std::vector<float> gpu = target.read_rgb();
  ASSERT_EQ(glGetError(), static_cast<GLenum>(GL_NO_ERROR));

  const Eigen::Matrix4d clip_to_world = camera.view_projection.cast<double>().inverse();
  const Eigen::Matrix3d env = camera.env_from_world.cast<double>();
  double worst = 0, worst_flipped = 0;
  for (int j = 0; j < kHeight; ++j) {
    for (int i = 0; i < kWidth; ++i) {
      const Eigen::Vector3d s = env * pixel_direction(clip_to_world, i, j, kWidth, kHeight);
      const Eigen::Vector2d uv = prt::sh::equirect_uv(s);
      const Eigen::Vector3d expected = kScale * bilinear(map, uv.x(), uv.y());
      // The same lookup with v flipped: a convention error the test must be able to see.
      const Eigen::Vector3d flipped = kScale * bilinear(map, uv.x(), 1 - uv.y());
      for (int c = 0; c < 3; ++c) {
        const double value =
            gpu[3 * static_cast<std::size_t>(j * kWidth + i) + static_cast<std::size_t>(c)];
        worst = std::max(worst, std::abs(value - expected[c]));
        worst_flipped = std::max(worst_flipped, std::abs(value - flipped[c]));
        ASSERT_NEAR(value, expected[c], kBilinearTolerance * kScale)
            << "pixel " << i << "," << j << " channel " << c << " (u, v) = " << uv.transpose();
      }
    }
  }
  std::printf("background: worst |gpu - cpu| %.3g (v flipped: %.3g)\n", worst, worst_flipped);
  EXPECT_GT(worst_flipped, 20 * kBilinearTolerance * kScale);
}

// The seam and the poles: a view straight up (+z) sees the zenith row and every u at once.
TEST(Display, BackgroundAcrossSeamAndPole) {
  prt::gl::Context context;
  const prt::Image map = random_map(12, 6, 5);
  constexpr int kSize = 40;
  const Eigen::Matrix4f view_projection =
      prt::gl::perspective(2.0f, 1.0f, 0.5f, 10.0f) *
      prt::gl::look_at(Eigen::Vector3f::Zero(), Eigen::Vector3f(0.0f, 0.0f, 1.0f),
                       Eigen::Vector3f(1.0f, 0.0f, 0.0f));
  prt::gl::Background background(map);
  prt::gl::OffscreenTarget target(kSize, kSize);
  target.clear();
  background.draw(view_projection, Eigen::Matrix3f::Identity());
  const std::vector<float> gpu = target.read_rgb();
  const Eigen::Matrix4d clip_to_world = view_projection.cast<double>().inverse();
  for (int j = 0; j < kSize; ++j)
    for (int i = 0; i < kSize; ++i) {
      const Eigen::Vector3d s = pixel_direction(clip_to_world, i, j, kSize, kSize);
      const Eigen::Vector2d uv = prt::sh::equirect_uv(s);
      const Eigen::Vector3d expected = bilinear(map, uv.x(), uv.y());
      for (int c = 0; c < 3; ++c)
        ASSERT_NEAR(gpu[3 * static_cast<std::size_t>(j * kSize + i) + static_cast<std::size_t>(c)],
                    expected[c], kBilinearTolerance)
            << "pixel " << i << "," << j << " channel " << c << " (u, v) = " << uv.transpose();
    }
}

TEST(Display, BackgroundFillsOnlyEmptyPixels) {
  prt::gl::Context context;
  const prt::Image map = random_map(16, 8, 7);
  constexpr int kWidth = 40, kHeight = 30;
  const Camera camera = test_camera(float(kWidth) / float(kHeight));
  prt::gl::Background background(map);
  prt::gl::OffscreenTarget target(kWidth, kHeight);

  // The background alone.
  target.clear();
  background.draw(camera.view_projection, camera.env_from_world);
  const std::vector<float> alone = target.read_rgb();

  // A triangle first (depth 0.625), then the background with blending and GL_LESS set by the
  // caller: the background must not blend, must pass at depth 1 and must not write depth.
  target.clear();
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDepthMask(GL_TRUE);
  const GLuint program = constant_triangle_program();
  draw_constant_triangle(program);
  const std::vector<float> triangle = target.read_rgb();
  glEnable(GL_BLEND);
  glBlendFunc(GL_ONE, GL_ONE);
  glDepthFunc(GL_LESS);
  background.draw(camera.view_projection, camera.env_from_world);
  EXPECT_TRUE(glIsEnabled(GL_DEPTH_TEST));
  EXPECT_FALSE(glIsEnabled(GL_BLEND));
  EXPECT_EQ(get_int(GL_DEPTH_FUNC), GL_LESS);
  EXPECT_EQ(get_int(GL_DEPTH_WRITEMASK), GL_TRUE);
  const std::vector<float> both = target.read_rgb();
  const std::vector<float> depth = read_depth(target);
  ASSERT_EQ(glGetError(), static_cast<GLenum>(GL_NO_ERROR));

  std::size_t covered = 0;
  for (std::size_t p = 0; p < depth.size(); ++p) {
    const bool is_triangle = triangle[3 * p] == -1.0f;
    if (is_triangle) {
      ++covered;
      EXPECT_NEAR(depth[p], 0.625f, kDepthTolerance) << "pixel " << p;
      for (std::size_t c = 0; c < 3; ++c)
        ASSERT_EQ(both[3 * p + c], triangle[3 * p + c]) << "covered pixel " << p << " changed";
    } else {
      EXPECT_EQ(depth[p], 1.0f) << "pixel " << p << ": the background wrote depth";
      for (std::size_t c = 0; c < 3; ++c)
        ASSERT_EQ(both[3 * p + c], alone[3 * p + c]) << "empty pixel " << p;
    }
  }
  EXPECT_GT(covered, depth.size() / 8);
  EXPECT_LT(covered, depth.size() / 2);
  glDeleteProgram(program);
}

TEST(Display, BackgroundRejectsEmptyMap) {
  prt::gl::Context context;
  EXPECT_THROW(prt::gl::Background{prt::Image{}}, std::invalid_argument);
  prt::Image bad = random_map(4, 2, 1);
  bad.rgb.pop_back();
  EXPECT_THROW(prt::gl::Background{bad}, std::invalid_argument);
}

TEST(Display, Rgb8TargetReadsTopRowFirst) {
  prt::gl::Context context;
  prt::gl::Rgb8Target target(5, 3);
  target.bind();
  GLint viewport[4] = {};
  glGetIntegerv(GL_VIEWPORT, viewport);
  EXPECT_EQ(viewport[2], 5);
  EXPECT_EQ(viewport[3], 3);
  glClearColor(0, 0, 0, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  glEnable(GL_SCISSOR_TEST);
  glScissor(0, 0, 5, 1);  // GL's bottom row: red
  glClearColor(1, 0, 0, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  glScissor(0, 2, 5, 1);  // GL's top row: green
  glClearColor(0, 1, 0, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  glScissor(4, 1, 1, 1);  // the middle row's last pixel: blue
  glClearColor(0, 0, 1, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  glDisable(GL_SCISSOR_TEST);
  const prt::render::Rgb8Image image = target.read();
  ASSERT_EQ(image.width, 5);
  ASSERT_EQ(image.height, 3);
  ASSERT_EQ(image.rgb.size(), 45u);
  const auto pixel = [&](int x, int y) {
    const std::size_t at = 3 * static_cast<std::size_t>(y * 5 + x);
    return std::vector<int>{image.rgb[at], image.rgb[at + 1], image.rgb[at + 2]};
  };
  for (int x = 0; x < 5; ++x) {
    EXPECT_EQ(pixel(x, 0), (std::vector<int>{0, 255, 0})) << x;  // top: green
    EXPECT_EQ(pixel(x, 2), (std::vector<int>{255, 0, 0})) << x;  // bottom: red
  }
  EXPECT_EQ(pixel(4, 1), (std::vector<int>{0, 0, 255}));
  EXPECT_EQ(pixel(0, 1), (std::vector<int>{0, 0, 0}));
  EXPECT_THROW(prt::gl::Rgb8Target(0, 3), std::runtime_error);
  EXPECT_THROW(prt::gl::Rgb8Target(3, -1), std::runtime_error);
}

TEST(Display, GpuTimerMeasuresADraw) {
  prt::gl::Context context;
  prt::gl::GpuTimer timer;
  EXPECT_EQ(timer.elapsed_ms(), 0.0);
  const prt::Image map = random_map(64, 32, 9);
  prt::gl::Background background(map);
  prt::gl::OffscreenTarget target(512, 512);
  target.clear();
  const Camera camera = test_camera(1.0f);
  for (int round = 0; round < 2; ++round) {
    timer.begin();
    for (int k = 0; k < 4; ++k) background.draw(camera.view_projection, camera.env_from_world);
    timer.end();
    const double ms = timer.elapsed_ms();
    std::printf("round %d: 4 background draws at 512 x 512: %.3f ms\n", round, ms);
    EXPECT_TRUE(std::isfinite(ms));
    EXPECT_GT(ms, 0.0);
    EXPECT_LT(ms, 60000.0);
    EXPECT_EQ(timer.elapsed_ms(), ms);  // read once, then remembered
  }
  EXPECT_EQ(glGetError(), static_cast<GLenum>(GL_NO_ERROR));
}

}  // namespace

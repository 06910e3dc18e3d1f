// The screen side of a frame: see render/gl/display.h.
//
// Both full-screen passes draw one triangle that covers the viewport, its corners made from
// gl_VertexID (a core profile still needs a bound vertex array object, so each pass owns an
// empty one). The fragment shaders work from gl_FragCoord (pixel centres) and the viewport, read
// with glGetIntegerv(GL_VIEWPORT) at draw time, rather than from interpolated varyings.
#include "render/gl/display.h"

#include <Eigen/LU>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "render/gl/gl_renderer.h"
#include "render/gl/shaders/shaders.h"

namespace prt::gl {
namespace {

GLuint build_program(const char* fragment, const std::string& name) {
  const GLuint vs = compile_shader(GL_VERTEX_SHADER, shaders::kFullScreenVert, name + " vertex");
  GLuint fs = 0, program = 0;
  try {
    fs = compile_shader(GL_FRAGMENT_SHADER, fragment, name + " fragment");
    program = link_program({vs, fs}, {}, name);
  } catch (...) {
    glDeleteShader(vs);
    if (fs) glDeleteShader(fs);
    throw;
  }
  glDeleteShader(vs);
  glDeleteShader(fs);
  return program;
}

void check_gl(const std::string& what) {
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR) throw std::runtime_error(what + ": GL error " + std::to_string(error));
}

void set_viewport_uniform(GLuint program) {
  GLint viewport[4] = {0, 0, 1, 1};
  glGetIntegerv(GL_VIEWPORT, viewport);
  glUniform4f(glGetUniformLocation(program, "u_viewport"), static_cast<float>(viewport[0]),
              static_cast<float>(viewport[1]), static_cast<float>(viewport[2]),
              static_cast<float>(viewport[3]));
}

}  // namespace

// ---- Background ----------------------------------------------------------------------------

Background::Background(const Image& equirect) {
  if (equirect.width <= 0 || equirect.height <= 0)
    throw std::invalid_argument("Background: empty environment map (" +
                                std::to_string(equirect.width) + " x " +
                                std::to_string(equirect.height) + ")");
  if (equirect.rgb.size() !=
      3 * static_cast<std::size_t>(equirect.width) * static_cast<std::size_t>(equirect.height))
    throw std::invalid_argument(
        "Background: environment map data size " + std::to_string(equirect.rgb.size()) +
        " is not 3 x " + std::to_string(equirect.width) + " x " + std::to_string(equirect.height));
  GLint max_size = 0;
  glGetIntegerv(GL_MAX_TEXTURE_SIZE, &max_size);
  if (equirect.width > max_size || equirect.height > max_size)
    throw std::runtime_error("Background: environment map " + std::to_string(equirect.width) +
                             " x " + std::to_string(equirect.height) +
                             " exceeds GL_MAX_TEXTURE_SIZE " + std::to_string(max_size));
  program_ = build_program(shaders::kBackgroundFrag, "background");
  glGenVertexArrays(1, &vao_);
  glGenTextures(1, &texture_);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, texture_);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB32F, equirect.width, equirect.height, 0, GL_RGB, GL_FLOAT,
               equirect.rgb.data());
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAX_LEVEL, 0);
  glBindTexture(GL_TEXTURE_2D, 0);
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR) {
    glDeleteTextures(1, &texture_);
    glDeleteVertexArrays(1, &vao_);
    glDeleteProgram(program_);
    throw std::runtime_error("Background: GL error " + std::to_string(error) +
                             " while uploading the environment map");
  }
}

Background::~Background() {
  glDeleteTextures(1, &texture_);
  glDeleteVertexArrays(1, &vao_);
  glDeleteProgram(program_);
}

void Background::draw(const Eigen::Matrix4f& view_projection, const Eigen::Matrix3f& env_from_world,
                      float scale) {
  // The inverse in double: a perspective matrix with a distant far plane is ill-conditioned.
  const Eigen::Matrix4f clip_to_world = view_projection.cast<double>().inverse().cast<float>();
  glUseProgram(program_);
  glUniformMatrix4fv(glGetUniformLocation(program_, "u_clip_to_world"), 1, GL_FALSE,
                     clip_to_world.data());  // Eigen is column-major, as GL expects
  glUniformMatrix3fv(glGetUniformLocation(program_, "u_env_from_world"), 1, GL_FALSE,
                     env_from_world.data());
  glUniform1f(glGetUniformLocation(program_, "u_scale"), scale);
  glUniform1i(glGetUniformLocation(program_, "u_map"), 0);
  set_viewport_uniform(program_);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, texture_);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LEQUAL);
  glDepthMask(GL_FALSE);
  glDisable(GL_BLEND);
  glBindVertexArray(vao_);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glBindVertexArray(0);
  glBindTexture(GL_TEXTURE_2D, 0);
  glUseProgram(0);
  glDepthFunc(GL_LESS);
  glDepthMask(GL_TRUE);
  check_gl("Background::draw");
}

// ---- Presenter -----------------------------------------------------------------------------

Presenter::Presenter() {
  program_ = build_program(shaders::kPresentFrag, "present");
  glGenVertexArrays(1, &vao_);
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR) {
    glDeleteVertexArrays(1, &vao_);
    glDeleteProgram(program_);
    throw std::runtime_error("Presenter: GL error " + std::to_string(error));
  }
}

Presenter::~Presenter() {
  glDeleteVertexArrays(1, &vao_);
  glDeleteProgram(program_);
}

void Presenter::present(GLuint source_texture, float exposure_ev) {
  glUseProgram(program_);
  glUniform1i(glGetUniformLocation(program_, "u_source"), 0);
  glUniform1f(glGetUniformLocation(program_, "u_gain"), std::exp2(exposure_ev));
  set_viewport_uniform(program_);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, source_texture);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);
  glBindVertexArray(vao_);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glBindVertexArray(0);
  glBindTexture(GL_TEXTURE_2D, 0);
  glUseProgram(0);
  check_gl("Presenter::present");
}

// ---- Rgb8Target ----------------------------------------------------------------------------

Rgb8Target::Rgb8Target(int width, int height)
    : fb_("Rgb8Target", width, height, GL_RGBA8, Framebuffer::Colour::Renderbuffer, false) {}

void Rgb8Target::bind() const { fb_.bind(); }

render::Rgb8Image Rgb8Target::read() const {
  glBindFramebuffer(GL_FRAMEBUFFER, fb_.id());
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  render::Rgb8Image image;
  image.width = fb_.width();
  image.height = fb_.height();
  image.rgb.resize(3 * static_cast<std::size_t>(image.width) *
                   static_cast<std::size_t>(image.height));
  glReadPixels(0, 0, image.width, image.height, GL_RGB, GL_UNSIGNED_BYTE, image.rgb.data());
  check_gl("Rgb8Target: readback failed");
  return render::flip_rows(image);
}

// ---- GpuTimer ------------------------------------------------------------------------------

GpuTimer::GpuTimer() {
  glGenQueries(1, &query_);
  check_gl("GpuTimer: glGenQueries");
}

GpuTimer::~GpuTimer() { glDeleteQueries(1, &query_); }

void GpuTimer::begin() {
  // A query still in flight is simply restarted: elapsed_ms() reports the newest pair.
  glBeginQuery(GL_TIME_ELAPSED, query_);
  check_gl("GpuTimer::begin");
}

void GpuTimer::end() {
  glEndQuery(GL_TIME_ELAPSED);
  check_gl("GpuTimer::end");
  pending_ = true;
}

double GpuTimer::elapsed_ms() {
  if (pending_) {
    GLuint64 nanoseconds = 0;
    glGetQueryObjectui64v(query_, GL_QUERY_RESULT, &nanoseconds);  // waits for the GPU
    check_gl("GpuTimer::elapsed_ms");
    last_ms_ = static_cast<double>(nanoseconds) * 1e-6;
    pending_ = false;
  }
  return last_ms_;
}

}  // namespace prt::gl

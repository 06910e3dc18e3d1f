#include "render/gl/gl_context.h"

#include <epoxy/gl.h>
// epoxy provides the GL declarations; GLFW must not include its own.
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include <stdexcept>
#include <string>

namespace prt::gl {
namespace {

std::string last_glfw_error() {
  const char* description = nullptr;
  int code = glfwGetError(&description);
  if (code == GLFW_NO_ERROR) return "unknown GLFW error";
  return std::string(description ? description : "no description") + " (GLFW error " +
         std::to_string(code) + ")";
}

std::string gl_string(GLenum name) {
  const GLubyte* s = glGetString(name);
  return s ? reinterpret_cast<const char*>(s) : "";
}

}  // namespace

Context::Context(const ContextOptions& options) {
  if (!glfwInit())
    throw std::runtime_error("cannot initialise GLFW: " + last_glfw_error() +
                             "; is there a display? (set DISPLAY or run under xvfb-run)");
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  glfwWindowHint(GLFW_VISIBLE, options.visible ? GLFW_TRUE : GLFW_FALSE);
  window_ =
      glfwCreateWindow(options.width, options.height, options.title.c_str(), nullptr, nullptr);
  if (!window_) {
    std::string why = last_glfw_error();
    glfwTerminate();
    throw std::runtime_error("cannot create an OpenGL 3.3 core context: " + why);
  }
  glfwMakeContextCurrent(window_);
  glGetIntegerv(GL_MAJOR_VERSION, &info_.major);
  glGetIntegerv(GL_MINOR_VERSION, &info_.minor);
  GLint mask = 0;
  glGetIntegerv(GL_CONTEXT_PROFILE_MASK, &mask);
  info_.core_profile = (mask & GL_CONTEXT_CORE_PROFILE_BIT) != 0;
  info_.version = gl_string(GL_VERSION);
  info_.renderer = gl_string(GL_RENDERER);
  info_.vendor = gl_string(GL_VENDOR);
  info_.glsl = gl_string(GL_SHADING_LANGUAGE_VERSION);
}

Context::~Context() {
  if (window_) glfwDestroyWindow(window_);
  glfwTerminate();
}

}  // namespace prt::gl

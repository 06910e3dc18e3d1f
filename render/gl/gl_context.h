// The window layer: a GLFW window that owns an OpenGL 3.3 core-profile context.
// It knows nothing of the renderer; the renderer (render/gl_*.h) knows nothing of GLFW.
#pragma once

#include <string>

struct GLFWwindow;

namespace prt::gl {

struct ContextInfo {
  int major = 0, minor = 0;  // the context's version, from GL_MAJOR_VERSION / GL_MINOR_VERSION
  bool core_profile = false;
  std::string version, renderer, vendor, glsl;
};

struct ContextOptions {
  int width = 1280, height = 720;
  bool visible = false;  // false: a hidden window, for headless rendering under Xvfb
  std::string title = "prt";
};

// Creates the window and makes its context current on the calling thread.
// Errors: throws std::runtime_error with GLFW's own message when there is no display (set
// DISPLAY, or run under xvfb-run) or the driver cannot give a 3.3 core context.
// One Context at a time per process (GLFW is initialised and terminated with it).
class Context {
 public:
  explicit Context(const ContextOptions& options = {});
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  GLFWwindow* window() const { return window_; }
  const ContextInfo& info() const { return info_; }

 private:
  GLFWwindow* window_ = nullptr;
  ContextInfo info_;
};

}  // namespace prt::gl

// GL object helpers (render/gl/gl_program.h) on a real OpenGL 3.3 context: compile and link
// failures carry the object's name and the driver's log.
#include "render/gl/gl_program.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "render/gl/gl_context.h"

namespace {

TEST(GlProgram, BrokenShaderThrowsWithInfoLog) {
  prt::gl::Context context;
  const std::string broken = "#version 330 core\nvoid main() { gl_Position = undeclared_x; }\n";
  try {
    prt::gl::compile_shader(GL_VERTEX_SHADER, broken, "broken-test-shader");
    FAIL() << "compiling a broken shader did not throw";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("broken-test-shader"), std::string::npos) << what;
    EXPECT_NE(what.find("undeclared_x"), std::string::npos) << "no info log in: " << what;
  }
}

TEST(GlProgram, LinkFailureThrowsWithInfoLog) {
  prt::gl::Context context;
  const GLuint vs = prt::gl::compile_shader(
      GL_VERTEX_SHADER, "#version 330 core\nout vec3 v_ok;\nvoid main() { v_ok = vec3(1.0); }\n",
      "link-test");
  try {
    prt::gl::link_program({vs}, {"v_not_declared"}, "link-test-program");
    glDeleteShader(vs);
    FAIL() << "linking with an unknown feedback varying did not throw";
  } catch (const std::runtime_error& e) {
    glDeleteShader(vs);
    const std::string what = e.what();
    EXPECT_NE(what.find("link-test-program"), std::string::npos) << what;
    EXPECT_GT(what.size(), std::string("cannot link program link-test-program: ").size()) << what;
  }
}

}  // namespace

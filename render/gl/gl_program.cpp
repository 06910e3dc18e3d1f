// GL object helpers (render/gl/gl_program.h).
#include "render/gl/gl_program.h"

#include <stdexcept>

namespace prt::gl {
namespace {

const char* stage_name(GLenum type) {
  switch (type) {
    case GL_VERTEX_SHADER: return "vertex";
    case GL_FRAGMENT_SHADER: return "fragment";
    case GL_GEOMETRY_SHADER: return "geometry";
    default: return "unknown-stage";
  }
}

}  // namespace

GLsizeiptr bytes_of(std::size_t count, std::size_t element) {
  return static_cast<GLsizeiptr>(count * element);
}

GLuint make_buffer(GLenum target, GLsizeiptr bytes, const void* data, GLenum usage) {
  GLuint buffer = 0;
  glGenBuffers(1, &buffer);
  glBindBuffer(target, buffer);
  glBufferData(target, bytes, data, usage);
  return buffer;
}

void upload_vec3s(const std::vector<Eigen::Vector3f>& values, GLuint location,
                  std::vector<GLuint>* buffers) {
  static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float));
  buffers->push_back(make_buffer(GL_ARRAY_BUFFER, bytes_of(values.size(), sizeof(Eigen::Vector3f)),
                                 values.data(), GL_STATIC_DRAW));
  glEnableVertexAttribArray(location);
  glVertexAttribPointer(location, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
}

// Runs `program` over `count` points with transform feedback into a fresh buffer of
// count x floats_per_vertex floats and returns it. The caller binds the vertex array.
std::vector<float> capture_points(std::size_t count, std::size_t floats_per_vertex,
                                  GLuint* feedback_buffer) {
  std::vector<float> out(count * floats_per_vertex);
  if (count == 0) return out;
  if (*feedback_buffer == 0) glGenBuffers(1, feedback_buffer);
  glBindBuffer(GL_TRANSFORM_FEEDBACK_BUFFER, *feedback_buffer);
  glBufferData(GL_TRANSFORM_FEEDBACK_BUFFER, bytes_of(out.size(), sizeof(float)), nullptr,
               GL_STREAM_READ);
  glBindBufferBase(GL_TRANSFORM_FEEDBACK_BUFFER, 0, *feedback_buffer);
  glEnable(GL_RASTERIZER_DISCARD);
  glBeginTransformFeedback(GL_POINTS);
  glDrawArrays(GL_POINTS, 0, static_cast<GLsizei>(count));
  glEndTransformFeedback();
  glDisable(GL_RASTERIZER_DISCARD);
  glBindBuffer(GL_TRANSFORM_FEEDBACK_BUFFER, *feedback_buffer);
  glGetBufferSubData(GL_TRANSFORM_FEEDBACK_BUFFER, 0, bytes_of(out.size(), sizeof(float)),
                     out.data());
  glBindBufferBase(GL_TRANSFORM_FEEDBACK_BUFFER, 0, 0);
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR)
    throw std::runtime_error("transform feedback failed: GL error " + std::to_string(error));
  return out;
}

GLuint compile_shader(GLenum type, const std::string& source, const std::string& name) {
  const GLuint shader = glCreateShader(type);
  if (shader == 0) throw std::runtime_error("glCreateShader failed for " + name);
  const char* text = source.c_str();
  const auto length = static_cast<GLint>(source.size());
  glShaderSource(shader, 1, &text, &length);
  glCompileShader(shader);
  GLint ok = GL_FALSE;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (ok != GL_TRUE) {
    GLint log_length = 0;
    glGetShaderiv(shader, GL_INFO_LOG_LENGTH, &log_length);
    std::string log(static_cast<std::size_t>(std::max(log_length, 1)), '\0');
    glGetShaderInfoLog(shader, static_cast<GLsizei>(log.size()), nullptr, log.data());
    glDeleteShader(shader);
    log.resize(log.find('\0') == std::string::npos ? log.size() : log.find('\0'));
    throw std::runtime_error("cannot compile " + std::string(stage_name(type)) + " shader " + name +
                             ": " + log);
  }
  return shader;
}

GLuint link_program(const std::vector<GLuint>& shaders,
                    const std::vector<std::string>& feedback_varyings, const std::string& name) {
  const GLuint program = glCreateProgram();
  if (program == 0) throw std::runtime_error("glCreateProgram failed for " + name);
  for (GLuint s : shaders) glAttachShader(program, s);
  if (!feedback_varyings.empty()) {
    std::vector<const char*> names;
    for (const std::string& v : feedback_varyings) names.push_back(v.c_str());
    glTransformFeedbackVaryings(program, static_cast<GLsizei>(names.size()), names.data(),
                                GL_INTERLEAVED_ATTRIBS);
  }
  glLinkProgram(program);
  for (GLuint s : shaders) glDetachShader(program, s);
  GLint ok = GL_FALSE;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (ok != GL_TRUE) {
    GLint log_length = 0;
    glGetProgramiv(program, GL_INFO_LOG_LENGTH, &log_length);
    std::string log(static_cast<std::size_t>(std::max(log_length, 1)), '\0');
    glGetProgramInfoLog(program, static_cast<GLsizei>(log.size()), nullptr, log.data());
    glDeleteProgram(program);
    log.resize(log.find('\0') == std::string::npos ? log.size() : log.find('\0'));
    throw std::runtime_error("cannot link program " + name + ": " + log);
  }
  return program;
}

}  // namespace prt::gl

// GL object helpers shared by the renderer, the display and the SH test hooks: shader
// compilation and linking with the driver's log in the error, buffers, vec3 attributes, and
// transform feedback of points. Every function needs a current OpenGL 3.3 core context.
#pragma once

#include <epoxy/gl.h>

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

namespace prt::gl {

// Compiles one shader stage. Throws std::runtime_error containing `name`, the stage and the
// driver's info log when compilation fails (the shader object is deleted first).
GLuint compile_shader(GLenum type, const std::string& source, const std::string& name);

// Links the given shader stages into a program; feedback_varyings (may be empty) are captured
// interleaved by transform feedback. Throws std::runtime_error with the info log on failure.
// The shaders stay owned by the caller.
GLuint link_program(const std::vector<GLuint>& shaders,
                    const std::vector<std::string>& feedback_varyings, const std::string& name);

// count x element bytes, as GL takes them.
GLsizeiptr bytes_of(std::size_t count, std::size_t element);
// A new buffer object bound to `target`, filled with `bytes` of `data` (null: uninitialised).
GLuint make_buffer(GLenum target, GLsizeiptr bytes, const void* data, GLenum usage);
// A GL_STATIC_DRAW buffer of `values` as the vec3 attribute at `location` of the bound vertex
// array; the buffer is appended to *buffers (the caller deletes it).
void upload_vec3s(const std::vector<Eigen::Vector3f>& values, GLuint location,
                  std::vector<GLuint>* buffers);
// Draws `count` points with the bound program and vertex array, capturing count x
// floats_per_vertex floats by transform feedback into *feedback_buffer (created when 0), and
// returns them. std::runtime_error when GL reports an error.
std::vector<float> capture_points(std::size_t count, std::size_t floats_per_vertex,
                                  GLuint* feedback_buffer);

}  // namespace prt::gl

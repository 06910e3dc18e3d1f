#include "render/gl/gl_renderer.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "host/core/error.h"
#include "host/cpca/supercluster.h"
#include "host/mesh/mesh_scale.h"
#include "render/gl/gl_program.h"
#include "render/gl/sh_glsl.h"
#include "render/gl/shaders/shaders.h"

namespace prt::gl {
namespace {

// draw_colours(): the main shader's positions and gl_Position (the same expression, declared
// invariant, so both programs rasterise identical depths); the colour comes from attribute 9,
// past the main shader's last weight attribute (5 + 4 - 1 = 8 at kMaxRendererPca = 16).
constexpr GLuint kColourLocation = 9;
static_assert(5 + (kMaxRendererPca + 3) / 4 <= static_cast<int>(kColourLocation));
// The transfer shader's per-vertex albedo a_albedo, past the supercluster slot (10).
constexpr GLuint kAlbedoLocation = 11;

// The vec4s of one cluster's constants (the uniform block of the multi-pass program).
int block_vec4s(int terms, int rows) {
  return static_cast<int>(cluster_block_bytes(terms, rows) / 16);
}

// uniform_block: the multi-pass program, which reads the current cluster's constants from a
// std140 uniform block (one cluster per pass); otherwise the single-pass program, which fetches
// each vertex's cluster from the buffer texture. kind decides the row weights: diffuse (rows =
// 1), exit (y(v) at sh_order = exit order) or incident (the lobe weights u(v) of render/cpu/lobe.h at
// sh_order = light order).
// super_clusters > 0 (with uniform_block): the supercluster program, whose block holds that many
// clusters' constants.
std::string vertex_shader(TransferKind kind, int sh_order, int terms, int rows, int weight_vec4s,
                          bool uniform_block, std::size_t super_clusters = 0) {
  std::string s = "#version 330 core\n";
  if (uniform_block)
    s += "#define UNIFORM_BLOCK 1\n#define BLOCK_VEC4S " +
         std::to_string(block_vec4s(terms, rows)) + "\n";
  if (super_clusters > 0) s += "#define SUPER_CLUSTERS " + std::to_string(super_clusters) + "\n";
  if (kind == TransferKind::Incident) s += "#define INCIDENT 1\n";
  s += "#define TERMS " + std::to_string(terms) + "\n";
  s += "#define ROWS " + std::to_string(rows) + "\n";
  s += "#define SH_ORDER " + std::to_string(sh_order) + "\n";
  s += "#define WEIGHT_VEC4S " + std::to_string(weight_vec4s) + "\n";
  // The shader's text with its marker line replaced by the SH evaluation (exit and incident).
  std::string body = shaders::kTransferVert;
  const std::string marker = "// @sh_functions@";
  const std::size_t at = body.find(marker);
  PRT_CHECK(at != std::string::npos);
  body.replace(at, marker.size(),
               rows > 1 ? sh_glsl_source(sh_order, kind == TransferKind::Incident) : "");
  s += body;
  return s;
}

}  // namespace

CpcaRenderer::CpcaRenderer(const CpcaFile& file) {
  const CpcaHeader& h = file.header;
  if (h.kind == TransferKind::Exit && (h.exit_order < 1 || h.exit_order > kMaxExitOrder))
    throw InputError("cpca", "exit order " + std::to_string(h.exit_order) +
                                 " is outside the renderer's range 1.." +
                                 std::to_string(kMaxExitOrder));
  if (h.kind == TransferKind::Incident &&
      (h.light_order < 1 || h.light_order > static_cast<std::uint32_t>(render::kMaxIncidentOrder)))
    throw InputError("cpca", "a transferred-incident file of light order " +
                                 std::to_string(h.light_order) +
                                 " is outside the renderer's range 1.." +
                                 std::to_string(render::kMaxIncidentOrder));
  kind_ = h.kind;
  sh_order_ = h.kind == TransferKind::Exit ? static_cast<int>(h.exit_order)
                                           : static_cast<int>(h.light_order);
  if (file.model.max_pca < 0 || file.model.max_pca > kMaxRendererPca)
    throw InputError("cpca", "max_pca " + std::to_string(file.model.max_pca) +
                                 " is above the renderer's limit " +
                                 std::to_string(kMaxRendererPca));
  if (!file.mesh.has_frames() && !file.mesh.positions.empty())
    throw InputError("cpca", "the mesh has no frames");
  vertices_ = file.mesh.positions.size();
  triangles_ = file.mesh.triangles.size();
  frame_exponent_ = range_exponent(file.mesh);
  clusters_ = file.model.clusters;
  terms_ = file.model.max_pca + 1;
  rows_ = static_cast<int>(h.rows());
  weight_vec4s_ = (file.model.max_pca + 3) / 4;
  if (file.model.assignment.size() != vertices_ ||
      file.model.weights.size() != vertices_ * static_cast<std::size_t>(file.model.max_pca))
    throw InternalError("CpcaRenderer: model sizes disagree with the mesh");

  // The index buffer: the full list, then each cluster's triangles (a vertex in the cluster).
  for (std::uint32_t k : file.model.assignment)
    if (k >= clusters_) throw InternalError("CpcaRenderer: cluster id out of range");
  std::vector<std::uint32_t> indices;
  indices.reserve(3 * triangles_);
  for (const auto& t : file.mesh.triangles) indices.insert(indices.end(), {t[0], t[1], t[2]});
  {
    std::vector<std::vector<std::uint32_t>> per_cluster(clusters_);
    for (const auto& t : file.mesh.triangles) {
      const std::uint32_t a = file.model.assignment[t[0]], b = file.model.assignment[t[1]],
                          c = file.model.assignment[t[2]];
      per_cluster[a].insert(per_cluster[a].end(), {t[0], t[1], t[2]});
      if (b != a) per_cluster[b].insert(per_cluster[b].end(), {t[0], t[1], t[2]});
      if (c != a && c != b) per_cluster[c].insert(per_cluster[c].end(), {t[0], t[1], t[2]});
    }
    cluster_first_.assign(clusters_, 0);
    cluster_count_.assign(clusters_, 0);
    for (std::size_t k = 0; k < clusters_; ++k) {
      cluster_first_[k] = indices.size() / 3;
      cluster_count_[k] = per_cluster[k].size() / 3;
      indices.insert(indices.end(), per_cluster[k].begin(), per_cluster[k].end());
    }
  }

  // The multi-pass program needs one cluster's constants in a uniform block: at most
  // GL_MAX_UNIFORM_BLOCK_SIZE bytes (16384 guaranteed by GL 3.3: 17 terms x 3 x 64 rows fit in
  // 13,056; an incident file of light order 10 with n' = 16 needs 20,400).
  GLint max_block = 0;
  glGetIntegerv(GL_MAX_UNIFORM_BLOCK_SIZE, &max_block);
  max_block_bytes_ = std::max(max_block, 0);
  assignment_ = file.model.assignment;
  full_indices_.assign(indices.begin(),
                       indices.begin() + static_cast<std::ptrdiff_t>(3 * triangles_));
  const std::size_t block_need = 16 * static_cast<std::size_t>(block_vec4s(terms_, rows_));
  if (block_need > static_cast<std::size_t>(std::max(max_block, 0)))
    multipass_unavailable_ = "one cluster's constants take " + std::to_string(block_need) +
                             " bytes, above this GL's GL_MAX_UNIFORM_BLOCK_SIZE " +
                             std::to_string(max_block) + " (use the single pass)";
  const bool multipass = multipass_unavailable_.empty();
  vertex_source_ = vertex_shader(kind_, sh_order_, terms_, rows_, weight_vec4s_, false);
  if (multipass)
    multipass_source_ = vertex_shader(kind_, sh_order_, terms_, rows_, weight_vec4s_, true);
  GLuint vs = 0, vs_multi = 0, fs = 0;
  try {
    vs = compile_shader(GL_VERTEX_SHADER, vertex_source_, "cpca vertex");
    if (multipass)
      vs_multi = compile_shader(GL_VERTEX_SHADER, multipass_source_, "cpca multi-pass vertex");
    fs = compile_shader(GL_FRAGMENT_SHADER, shaders::kRadianceFrag, "cpca fragment");
    program_ = link_program({vs, fs}, {"v_radiance"}, "cpca");
    if (multipass) multipass_program_ = link_program({vs_multi, fs}, {}, "cpca multi-pass");
  } catch (...) {
    for (GLuint sh : {vs, vs_multi, fs})
      if (sh) glDeleteShader(sh);
    if (program_) glDeleteProgram(program_);
    program_ = 0;
    throw;
  }
  for (GLuint sh : {vs, vs_multi, fs})
    if (sh) glDeleteShader(sh);
  if (multipass)
    glUniformBlockBinding(multipass_program_,
                          glGetUniformBlockIndex(multipass_program_, "ClusterConstants"), 0);

  glGenVertexArrays(1, &vao_);
  glBindVertexArray(vao_);
  upload_vec3s(frame_exponent_ == 0 ? file.mesh.positions
                                    : scale_by_power_of_two(file.mesh, frame_exponent_).positions,
               0, &buffers_);
  upload_vec3s(file.mesh.normals, 1, &buffers_);
  upload_vec3s(file.mesh.tangents, 2, &buffers_);
  upload_vec3s(file.mesh.bitangents, 3, &buffers_);
  // The vertex's own albedo alpha_p (ones without a per-vertex albedo: the radiance unchanged).
  upload_vec3s(file.mesh.has_albedo()
                   ? file.mesh.albedo
                   : std::vector<Eigen::Vector3f>(vertices_, Eigen::Vector3f::Ones()),
               kAlbedoLocation, &buffers_);
  buffers_.push_back(make_buffer(GL_ARRAY_BUFFER, bytes_of(vertices_, sizeof(std::uint32_t)),
                                 file.model.assignment.data(), GL_STATIC_DRAW));
  glEnableVertexAttribArray(4);
  glVertexAttribIPointer(4, 1, GL_UNSIGNED_INT, 0, nullptr);
  if (weight_vec4s_ > 0) {
    const auto stride = static_cast<std::size_t>(file.model.max_pca);
    const auto padded = static_cast<std::size_t>(4 * weight_vec4s_);
    std::vector<float> weights(vertices_ * padded, 0.0f);
    for (std::size_t p = 0; p < vertices_; ++p)
      std::copy_n(file.model.weights.begin() + static_cast<std::ptrdiff_t>(p * stride), stride,
                  weights.begin() + static_cast<std::ptrdiff_t>(p * padded));
    buffers_.push_back(make_buffer(GL_ARRAY_BUFFER, bytes_of(weights.size(), sizeof(float)),
                                   weights.data(), GL_STATIC_DRAW));
    for (int j = 0; j < weight_vec4s_; ++j) {
      const auto location = static_cast<GLuint>(5 + j);
      glEnableVertexAttribArray(location);
      glVertexAttribPointer(
          location, 4, GL_FLOAT, GL_FALSE, static_cast<GLsizei>(padded * sizeof(float)),
          reinterpret_cast<const void*>(
              static_cast<std::uintptr_t>(static_cast<std::size_t>(j) * 4 * sizeof(float))));
    }
  }
  static_assert(sizeof(decltype(file.mesh.triangles)::value_type) == 3 * sizeof(std::uint32_t));
  index_buffer_ =
      make_buffer(GL_ELEMENT_ARRAY_BUFFER, bytes_of(indices.size(), sizeof(std::uint32_t)),
                  indices.data(), GL_STATIC_DRAW);
  glBindVertexArray(0);
  glBindBuffer(GL_ARRAY_BUFFER, 0);

  glGenBuffers(1, &constants_buffer_);
  glGenTextures(1, &constants_texture_);
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR) {
    release();  // the destructor does not run for a constructor that throws
    throw std::runtime_error("CpcaRenderer: GL error " + std::to_string(error) +
                             " while uploading the mesh");
  }
}

CpcaRenderer::~CpcaRenderer() { release(); }

void CpcaRenderer::release() {
  if (feedback_buffer_) glDeleteBuffers(1, &feedback_buffer_);
  if (constants_texture_) glDeleteTextures(1, &constants_texture_);
  if (constants_buffer_) glDeleteBuffers(1, &constants_buffer_);
  if (index_buffer_) glDeleteBuffers(1, &index_buffer_);
  if (!buffers_.empty()) glDeleteBuffers(static_cast<GLsizei>(buffers_.size()), buffers_.data());
  if (vao_) glDeleteVertexArrays(1, &vao_);
  if (program_) glDeleteProgram(program_);
  if (colour_buffer_) glDeleteBuffers(1, &colour_buffer_);
  if (colour_program_) glDeleteProgram(colour_program_);
  if (multipass_program_) glDeleteProgram(multipass_program_);
  if (uniform_buffer_) glDeleteBuffers(1, &uniform_buffer_);
  multipass_program_ = uniform_buffer_ = 0;
  if (super_program_) glDeleteProgram(super_program_);
  for (GLuint b : {super_index_buffer_, slot_buffer_, super_uniform_})
    if (b) glDeleteBuffers(1, &b);
  super_program_ = super_index_buffer_ = slot_buffer_ = super_uniform_ = 0;
  feedback_buffer_ = constants_texture_ = constants_buffer_ = index_buffer_ = vao_ = program_ = 0;
  colour_buffer_ = colour_program_ = 0;
  buffers_.clear();
}

void CpcaRenderer::upload_constants(const render::ClusterConstants& constants) {
  const std::size_t expected =
      clusters_ * static_cast<std::size_t>(terms_) * 3 * static_cast<std::size_t>(rows_);
  if (constants.clusters != clusters_ || constants.terms != terms_ || constants.rows != rows_ ||
      constants.values.size() != expected)
    throw InternalError(
        "CpcaRenderer: cluster constants (" + std::to_string(constants.clusters) + " x " +
        std::to_string(constants.terms) + " x 3 x " + std::to_string(constants.rows) + ", " +
        std::to_string(constants.values.size()) + " values) disagree with the file");
  // Repack into vec4 texels (gl_renderer.h): diffuse (k, i) -> (E[..][0][0], E[..][1][0],
  // E[..][2][0], 0); exit and incident (k, i, c) -> the rows in ceil(rows / 4) texels,
  // zero-padded.
  const std::size_t r4 = rows_ == 1 ? 1 : (static_cast<std::size_t>(rows_) + 3) / 4;
  const std::size_t blocks = clusters_ * static_cast<std::size_t>(terms_);
  const std::size_t texels = rows_ == 1 ? blocks : blocks * 3 * r4;
  GLint max_texels = 0;
  glGetIntegerv(GL_MAX_TEXTURE_BUFFER_SIZE, &max_texels);
  if (texels > static_cast<std::size_t>(max_texels))
    throw std::runtime_error("CpcaRenderer: " + std::to_string(texels) +
                             " constant texels exceed GL_MAX_TEXTURE_BUFFER_SIZE " +
                             std::to_string(max_texels));
  // An empty buffer store is not attachable everywhere: keep at least one texel.
  packed_.assign(4 * std::max<std::size_t>(1, texels), 0.0f);
  const std::size_t rows = static_cast<std::size_t>(rows_);
  for (std::size_t b = 0; b < blocks; ++b)
    for (std::size_t c = 0; c < 3; ++c) {
      const float* src = &constants.values[(b * 3 + c) * rows];
      if (rows_ == 1)
        packed_[4 * b + c] = src[0];
      else
        std::copy_n(src, rows, &packed_[4 * (b * 3 + c) * r4]);
    }
  const std::vector<float>& data = packed_;
  // The multi-pass copy: cluster k's block at k * stride in one uniform buffer, the stride
  // rounded up to GL_UNIFORM_BUFFER_OFFSET_ALIGNMENT for glBindBufferRange.
  GLint align = 256;
  glGetIntegerv(GL_UNIFORM_BUFFER_OFFSET_ALIGNMENT, &align);
  const std::size_t block_floats = 4 * (texels / std::max<std::size_t>(1, clusters_));
  block_bytes_ = std::max<std::size_t>(16, block_floats * sizeof(float));
  const std::size_t a = static_cast<std::size_t>(std::max(align, 16));
  block_stride_ = (block_bytes_ + a - 1) / a * a;
  staged_.assign(std::max<std::size_t>(1, clusters_) * block_stride_ / sizeof(float), 0.0f);
  for (std::size_t k = 0; k < clusters_; ++k)
    std::copy_n(&packed_[k * block_floats], block_floats,
                &staged_[k * block_stride_ / sizeof(float)]);
  if (!uniform_buffer_) glGenBuffers(1, &uniform_buffer_);
  glBindBuffer(GL_UNIFORM_BUFFER, uniform_buffer_);
  glBufferData(GL_UNIFORM_BUFFER, bytes_of(staged_.size(), sizeof(float)), staged_.data(),
               GL_DYNAMIC_DRAW);
  if (super_program_ && !super_texture_) {
    // Supercluster s's region at s * region stride; its slot i (cluster cluster_of_slot_) at
    // i * block_floats inside it.
    const std::size_t region_floats = super_region_stride_ / sizeof(float);
    super_staged_.assign(super_count_.size() * region_floats, 0.0f);
    for (std::size_t sc = 0; sc < super_count_.size(); ++sc)
      for (std::size_t i = 0; i < super_slots_[sc]; ++i) {
        const std::size_t k = cluster_of_slot_[super_first_slot_[sc] + i];
        std::copy_n(&packed_[k * block_floats], block_floats,
                    &super_staged_[sc * region_floats + i * block_floats]);
      }
    glBindBuffer(GL_UNIFORM_BUFFER, super_uniform_);
    glBufferData(GL_UNIFORM_BUFFER, bytes_of(super_staged_.size(), sizeof(float)),
                 super_staged_.data(), GL_DYNAMIC_DRAW);
  }
  glBindBuffer(GL_UNIFORM_BUFFER, 0);
  glBindBuffer(GL_TEXTURE_BUFFER, constants_buffer_);
  glBufferData(GL_TEXTURE_BUFFER, bytes_of(data.size(), sizeof(float)), data.data(),
               GL_DYNAMIC_DRAW);
  glBindBuffer(GL_TEXTURE_BUFFER, 0);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_BUFFER, constants_texture_);
  glTexBuffer(GL_TEXTURE_BUFFER, GL_RGBA32F, constants_buffer_);
  glBindTexture(GL_TEXTURE_BUFFER, 0);
  have_constants_ = true;
}

void CpcaRenderer::bind_common(const Eigen::Vector3d& eye, const Eigen::Matrix4f& view_projection) {
  if (!have_constants_) throw InternalError("CpcaRenderer: no constants uploaded");
  use_program(program_, eye, view_projection);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_BUFFER, constants_texture_);
  glUniform1i(glGetUniformLocation(program_, "u_constants"), 0);
  glUniform1i(glGetUniformLocation(program_, "u_depth_only"), 0);
  glBindVertexArray(vao_);
}

void CpcaRenderer::set_lobe(const render::IncidentLobe& lobe) {
  if (kind_ != TransferKind::Incident)
    throw InternalError("CpcaRenderer::set_lobe: the file is not transferred-incident");
  if (lobe.order != sh_order_ || lobe.g.size() != static_cast<std::size_t>(sh_order_))
    throw InternalError("CpcaRenderer::set_lobe: a lobe of order " + std::to_string(lobe.order) +
                        " for a file of light order " + std::to_string(sh_order_));
  lobe_ = lobe;
  have_lobe_ = true;
}

void CpcaRenderer::use_program(GLuint program, const Eigen::Vector3d& eye,
                               const Eigen::Matrix4f& view_projection) const {
  glUseProgram(program);
  set_lobe_uniforms(program);
  set_eye(program, eye);
  glUniformMatrix4fv(glGetUniformLocation(program, "u_view_projection"), 1, GL_FALSE,
                     view_projection.data());  // Eigen is column-major, as GL expects
}

void CpcaRenderer::set_eye(GLuint program, const Eigen::Vector3d& eye) const {
  const Eigen::Vector3f e = (std::ldexp(1.0, frame_exponent_) * eye).cast<float>();
  glUniform3f(glGetUniformLocation(program, "u_eye"), e.x(), e.y(), e.z());
}

void CpcaRenderer::set_lobe_uniforms(GLuint program) const {
  if (kind_ != TransferKind::Incident) return;
  if (!have_lobe_) throw InternalError("CpcaRenderer: no lobe set for a transferred-incident file");
  std::vector<float> g(lobe_.g.begin(), lobe_.g.end());
  glUniform1i(glGetUniformLocation(program, "u_lobe_mirror"), lobe_.mirror ? 1 : 0);
  glUniform1fv(glGetUniformLocation(program, "u_lobe_g"), static_cast<GLsizei>(g.size()), g.data());
  glUniform1f(glGetUniformLocation(program, "u_lobe_dipole"), static_cast<float>(lobe_.dipole));
  glUniform3f(glGetUniformLocation(program, "u_albedo"), static_cast<float>(lobe_.albedo[0]),
              static_cast<float>(lobe_.albedo[1]), static_cast<float>(lobe_.albedo[2]));
}

std::vector<float> CpcaRenderer::vertex_radiance_gpu(const render::ClusterConstants& constants,
                                                     const Eigen::Vector3d& eye) {
  upload_constants(constants);
  bind_common(eye, Eigen::Matrix4f::Identity());
  glUniform1i(glGetUniformLocation(program_, "u_cluster"), -1);
  std::vector<float> out;
  try {
    out = capture_points(vertices_, 3, &feedback_buffer_);
  } catch (...) {
    glBindVertexArray(0);
    glUseProgram(0);
    throw;
  }
  glBindVertexArray(0);
  glUseProgram(0);
  return out;
}

void CpcaRenderer::draw(const Eigen::Vector3d& eye, const Eigen::Matrix4f& view_projection) {
  bind_common(eye, view_projection);
  glUniform1i(glGetUniformLocation(program_, "u_cluster"), -1);
  if (triangles_ > 0)
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(3 * triangles_), GL_UNSIGNED_INT, nullptr);
  glBindVertexArray(0);
  glUseProgram(0);
}

void CpcaRenderer::draw_multipass(const Eigen::Vector3d& eye,
                                  const Eigen::Matrix4f& view_projection) {
  if (!have_constants_) throw InternalError("CpcaRenderer: no constants uploaded");
  if (!multipass_unavailable_.empty())
    throw std::runtime_error("CpcaRenderer: no multi-pass loop: " + multipass_unavailable_);
  const GLuint p = multipass_program_;
  use_program(p, eye, view_projection);
  const GLint cluster = glGetUniformLocation(p, "u_cluster");
  const GLint depth_only = glGetUniformLocation(p, "u_depth_only");
  glBindVertexArray(vao_);
  auto bind_block = [&](std::size_t k) {
    glBindBufferRange(GL_UNIFORM_BUFFER, 0, uniform_buffer_,
                      static_cast<GLintptr>(k * block_stride_),
                      static_cast<GLsizeiptr>(block_bytes_));
  };
  // 1. Depth only (the shader skips the radiance sum; a block is bound, though unread).
  bind_block(0);
  glUniform1i(cluster, -1);
  depth_pass_then_additive(depth_only);
  // 2. Add each cluster's contribution where its triangles are the visible surface, with the
  // cluster's constants as the pass's uniform block.
  for (std::size_t k = 0; k < clusters_; ++k) {
    if (cluster_count_[k] == 0) continue;
    bind_block(k);
    glUniform1i(cluster, static_cast<GLint>(k));
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(3 * cluster_count_[k]), GL_UNSIGNED_INT,
                   reinterpret_cast<const void*>(
                       static_cast<std::uintptr_t>(cluster_first_[k] * 3 * sizeof(std::uint32_t))));
  }
  end_additive();
  glBindVertexArray(0);
  glUseProgram(0);
}

void CpcaRenderer::depth_pass_then_additive(GLint depth_only) const {
  glEnable(GL_DEPTH_TEST);
  glUniform1i(depth_only, 1);
  glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
  glDepthMask(GL_TRUE);
  glDepthFunc(GL_LESS);
  if (triangles_ > 0)
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(3 * triangles_), GL_UNSIGNED_INT, nullptr);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glDepthMask(GL_FALSE);
  glDepthFunc(GL_EQUAL);
  glUniform1i(depth_only, 0);
  glEnable(GL_BLEND);
  glBlendEquation(GL_FUNC_ADD);
  glBlendFunc(GL_ONE, GL_ONE);
}

void CpcaRenderer::end_additive() const {
  glBindBufferBase(GL_UNIFORM_BUFFER, 0, 0);
  glDisable(GL_BLEND);
  glDepthMask(GL_TRUE);
  glDepthFunc(GL_LESS);
}

void CpcaRenderer::draw_colours(const std::vector<float>& rgb,
                                const Eigen::Matrix4f& view_projection) {
  if (rgb.size() != 3 * vertices_)
    throw InternalError("CpcaRenderer::draw_colours: " + std::to_string(rgb.size()) +
                        " colour values for " + std::to_string(vertices_) + " vertices");
  if (colour_program_ == 0) {  // built on first use: only some viewer modes need it
    const GLuint vs = compile_shader(GL_VERTEX_SHADER, shaders::kColourVert, "colour vertex");
    GLuint fs = 0;
    try {
      fs = compile_shader(GL_FRAGMENT_SHADER, shaders::kRadianceFrag, "colour fragment");
      colour_program_ = link_program({vs, fs}, {}, "colour");
    } catch (...) {
      glDeleteShader(vs);
      if (fs) glDeleteShader(fs);
      throw;
    }
    glDeleteShader(vs);
    glDeleteShader(fs);
  }
  if (colour_buffer_ == 0) glGenBuffers(1, &colour_buffer_);
  glBindVertexArray(vao_);
  glBindBuffer(GL_ARRAY_BUFFER, colour_buffer_);
  // At least one element: a zero-sized store is not a valid attribute source everywhere.
  const std::vector<float> one(3, 0.0f);
  const std::vector<float>& data = rgb.empty() ? one : rgb;
  glBufferData(GL_ARRAY_BUFFER, bytes_of(data.size(), sizeof(float)), data.data(), GL_STREAM_DRAW);
  glVertexAttribPointer(kColourLocation, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
  glEnableVertexAttribArray(kColourLocation);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  glUseProgram(colour_program_);
  glUniformMatrix4fv(glGetUniformLocation(colour_program_, "u_view_projection"), 1, GL_FALSE,
                     view_projection.data());
  if (triangles_ > 0)
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(3 * triangles_), GL_UNSIGNED_INT, nullptr);
  // Attribute 9 stays off outside this draw, so the main program's vertex array is unchanged.
  glDisableVertexAttribArray(kColourLocation);
  glBindVertexArray(0);
  glUseProgram(0);
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR)
    throw std::runtime_error("CpcaRenderer::draw_colours: GL error " + std::to_string(error));
}

std::size_t CpcaRenderer::max_clusters_per_draw() const {
  return static_cast<std::size_t>(max_block_bytes_) /
         (16 * static_cast<std::size_t>(block_vec4s(terms_, rows_)));
}

std::string CpcaRenderer::set_superclusters(const std::vector<std::uint32_t>& of_cluster,
                                            SuperclusterConstants source) {
  if (of_cluster.size() != clusters_)
    throw InternalError("CpcaRenderer::set_superclusters: " + std::to_string(of_cluster.size()) +
                        " supercluster ids for " + std::to_string(clusters_) + " clusters");
  std::size_t count = 0;
  for (std::uint32_t s : of_cluster) count = std::max<std::size_t>(count, std::size_t{s} + 1);
  std::vector<std::size_t> slots(count, 0);
  for (std::uint32_t s : of_cluster) ++slots[s];
  for (std::size_t n : slots)
    if (n == 0) throw InternalError("CpcaRenderer::set_superclusters: an unused supercluster id");
  const std::size_t largest = count ? *std::max_element(slots.begin(), slots.end()) : 0;
  const std::size_t block = 16 * static_cast<std::size_t>(block_vec4s(terms_, rows_));
  const bool texture = source == SuperclusterConstants::BufferTexture;
  if (!texture && largest * block > static_cast<std::size_t>(max_block_bytes_))
    return "the largest supercluster has " + std::to_string(largest) + " clusters, whose " +
           "constants take " + std::to_string(largest * block) +
           " bytes, above this GL's GL_MAX_UNIFORM_BLOCK_SIZE " + std::to_string(max_block_bytes_) +
           " (it holds " + std::to_string(max_clusters_per_draw()) + " clusters per draw)";
  // Slots in supercluster order, clusters in increasing id inside each.
  super_first_slot_.assign(count, 0);
  for (std::size_t s = 1; s < count; ++s)
    super_first_slot_[s] = super_first_slot_[s - 1] + slots[s - 1];
  super_slots_ = slots;
  cluster_of_slot_.assign(clusters_, 0);
  std::vector<std::uint32_t> slot_of_cluster(clusters_);
  {
    std::vector<std::size_t> fill = super_first_slot_;
    for (std::size_t k = 0; k < clusters_; ++k) {
      const std::size_t slot = fill[of_cluster[k]]++;
      cluster_of_slot_[slot] = static_cast<std::uint32_t>(k);
      slot_of_cluster[k] = static_cast<std::uint32_t>(slot);
    }
  }
  const auto lists =
      cpca::supercluster_triangles(assignment_, of_cluster, full_indices_.data(), triangles_);
  std::vector<std::uint32_t> indices = full_indices_;
  super_first_.assign(count, 0);
  super_count_.assign(count, 0);
  for (std::size_t s = 0; s < count; ++s) {
    super_first_[s] = indices.size() / 3;
    super_count_[s] = lists[s].size();
    for (std::uint32_t t : lists[s])
      indices.insert(indices.end(), full_indices_.begin() + 3 * std::ptrdiff_t{t},
                     full_indices_.begin() + 3 * std::ptrdiff_t{t} + 3);
  }
  std::vector<std::uint32_t> slot_of_vertex(vertices_);
  for (std::size_t p = 0; p < vertices_; ++p) slot_of_vertex[p] = slot_of_cluster[assignment_[p]];

  // The program for blocks of `largest` clusters (rebuilt for each grouping).
  const std::string shader_source = vertex_shader(kind_, sh_order_, terms_, rows_, weight_vec4s_,
                                                  !texture, std::max<std::size_t>(1, largest));
  GLuint vs = 0, fs = 0, program = 0;
  try {
    vs = compile_shader(GL_VERTEX_SHADER, shader_source, "cpca supercluster vertex");
    fs = compile_shader(GL_FRAGMENT_SHADER, shaders::kRadianceFrag, "cpca fragment");
    program = link_program({vs, fs}, {}, "cpca supercluster");
  } catch (...) {
    for (GLuint sh : {vs, fs})
      if (sh) glDeleteShader(sh);
    throw;
  }
  glDeleteShader(vs);
  glDeleteShader(fs);
  if (super_program_) glDeleteProgram(super_program_);
  super_program_ = program;
  if (const GLuint index = glGetUniformBlockIndex(super_program_, "ClusterConstants");
      index != GL_INVALID_INDEX)
    glUniformBlockBinding(super_program_, index, 0);
  super_max_ = std::max<std::size_t>(1, largest);
  GLint align = 256;
  glGetIntegerv(GL_UNIFORM_BUFFER_OFFSET_ALIGNMENT, &align);
  const std::size_t a = static_cast<std::size_t>(std::max(align, 16));
  super_region_stride_ = (super_max_ * block + a - 1) / a * a;

  if (!super_index_buffer_) glGenBuffers(1, &super_index_buffer_);
  glBindBuffer(GL_ARRAY_BUFFER, super_index_buffer_);  // filled outside the vertex array
  glBufferData(GL_ARRAY_BUFFER, bytes_of(indices.size(), sizeof(std::uint32_t)), indices.data(),
               GL_STATIC_DRAW);
  glBindVertexArray(vao_);
  if (!slot_buffer_) glGenBuffers(1, &slot_buffer_);
  glBindBuffer(GL_ARRAY_BUFFER, slot_buffer_);
  const std::vector<std::uint32_t> one(1, 0);
  const std::vector<std::uint32_t>& slot_data = slot_of_vertex.empty() ? one : slot_of_vertex;
  glBufferData(GL_ARRAY_BUFFER, bytes_of(slot_data.size(), sizeof(std::uint32_t)), slot_data.data(),
               GL_STATIC_DRAW);
  glEnableVertexAttribArray(10);
  glVertexAttribIPointer(10, 1, GL_UNSIGNED_INT, 0, nullptr);
  glBindVertexArray(0);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  if (!super_uniform_) glGenBuffers(1, &super_uniform_);
  super_texture_ = texture;
  have_constants_ = false;  // the supercluster copy is staged by the next upload_constants
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR)
    throw std::runtime_error("CpcaRenderer::set_superclusters: GL error " + std::to_string(error));
  return "";
}

std::size_t CpcaRenderer::supercluster_triangles_drawn() const {
  std::size_t sum = 0;
  for (std::size_t n : super_count_) sum += n;
  return sum;
}

void CpcaRenderer::draw_superclusters(const Eigen::Vector3d& eye,
                                      const Eigen::Matrix4f& view_projection) {
  if (!have_constants_) throw InternalError("CpcaRenderer: no constants uploaded");
  if (!super_program_) throw InternalError("CpcaRenderer: no superclusters set");
  const GLuint p = super_program_;
  use_program(p, eye, view_projection);
  const GLint first_slot = glGetUniformLocation(p, "u_first_slot");
  const GLint slot_count = glGetUniformLocation(p, "u_slot_count");
  const GLint depth_only = glGetUniformLocation(p, "u_depth_only");
  glUniform1i(glGetUniformLocation(p, "u_cluster"), -1);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_BUFFER, constants_texture_);
  glUniform1i(glGetUniformLocation(p, "u_constants"), 0);
  glBindVertexArray(vao_);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, super_index_buffer_);
  const auto bind_block = [&](std::size_t s) {
    if (super_texture_) return;
    glBindBufferRange(GL_UNIFORM_BUFFER, 0, super_uniform_,
                      static_cast<GLintptr>(s * super_region_stride_),
                      static_cast<GLsizeiptr>(
                          super_max_ * 16 * static_cast<std::size_t>(block_vec4s(terms_, rows_))));
  };
  bind_block(0);
  glUniform1i(first_slot, 0);
  glUniform1i(slot_count, 0);
  depth_pass_then_additive(depth_only);
  for (std::size_t s = 0; s < super_count_.size(); ++s) {
    if (super_count_[s] == 0) continue;
    bind_block(s);
    glUniform1i(first_slot, static_cast<GLint>(super_first_slot_[s]));
    glUniform1i(slot_count, static_cast<GLint>(super_slots_[s]));
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(3 * super_count_[s]), GL_UNSIGNED_INT,
                   reinterpret_cast<const void*>(
                       static_cast<std::uintptr_t>(super_first_[s] * 3 * sizeof(std::uint32_t))));
  }
  end_additive();
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, index_buffer_);  // the vertex array's own list again
  glBindVertexArray(0);
  glUseProgram(0);
}

double CpcaRenderer::overdraw() const {
  if (triangles_ == 0) return 1.0;
  std::size_t sum = 0;
  for (std::size_t n : cluster_count_) sum += n;
  return static_cast<double>(sum) / static_cast<double>(triangles_);
}

OffscreenTarget::OffscreenTarget(int width, int height)
    : fb_("OffscreenTarget", width, height, GL_RGBA32F, Framebuffer::Colour::Texture, true) {}

void OffscreenTarget::bind() const { fb_.bind(); }

void OffscreenTarget::clear() const {
  bind();
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glDepthMask(GL_TRUE);
  glClearColor(0.0f, 0.0f, 0.0f, 0.0f);
  glClearDepth(1.0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
}

std::vector<float> OffscreenTarget::read_rgb() const {
  const int w = fb_.width(), h = fb_.height();
  glBindFramebuffer(GL_FRAMEBUFFER, fb_.id());
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  std::vector<float> out(3 * static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  glReadPixels(0, 0, w, h, GL_RGB, GL_FLOAT, out.data());
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR)
    throw std::runtime_error("OffscreenTarget: readback failed: GL error " + std::to_string(error));
  return out;
}

Eigen::Matrix4f perspective(float fovy, float aspect, float near, float far) {
  const float f = 1.0f / std::tan(fovy / 2.0f);
  Eigen::Matrix4f m = Eigen::Matrix4f::Zero();
  m(0, 0) = f / aspect;
  m(1, 1) = f;
  m(2, 2) = (far + near) / (near - far);
  m(2, 3) = 2.0f * far * near / (near - far);
  m(3, 2) = -1.0f;
  return m;
}

Eigen::Matrix4f look_at(const Eigen::Vector3f& eye, const Eigen::Vector3f& target,
                        const Eigen::Vector3f& up) {
  const Eigen::Vector3f f = (target - eye).normalized();
  const Eigen::Vector3f s = f.cross(up).normalized();
  const Eigen::Vector3f u = s.cross(f);
  Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
  m.block<1, 3>(0, 0) = s.transpose();
  m.block<1, 3>(1, 0) = u.transpose();
  m.block<1, 3>(2, 0) = -f.transpose();
  m(0, 3) = -s.dot(eye);
  m(1, 3) = -u.dot(eye);
  m(2, 3) = f.dot(eye);
  return m;
}

}  // namespace prt::gl

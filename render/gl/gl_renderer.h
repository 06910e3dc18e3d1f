// The GPU half of the per-vertex CPCA evaluation (docs/render.md; Sloan et al. 2003, section 6):
// a GLSL 330 core vertex shader that forms e_p from the per-frame cluster constants of
// render/cpu/shading.h and outputs the radiance towards the eye. Tests compare it against the CPU
// formula of render/cpu/shading.h (tests/render/gl/gl_renderer_test.cpp).
//
// Everything here needs a current OpenGL 3.3 core context on the calling thread (render/
// gl_context.h); objects must be destroyed while that context is still current.
//
// Vertex attributes (one VBO each, non-interleaved):
//   location 0 vec3 position, 1 vec3 normal, 2 vec3 tangent, 3 vec3 bitangent,
//   4 uint cluster id (integer attribute, glVertexAttribIPointer),
//   5 .. 5 + ceil(max_pca / 4) - 1: vec4 weights (w^1 .. w^max_pca, zero-padded to a multiple
//   of 4; no weight attributes at all when max_pca = 0).
//   10 uint supercluster slot (after set_superclusters only).
// Triangles go to one index buffer (GL_ELEMENT_ARRAY_BUFFER of the vertex array object): first
// every triangle in file order (single pass, depth pass), then for each cluster k in turn the
// triangles with at least one vertex in k, in file order (the multi-pass ranges). Superclusters
// have a second index buffer: every triangle, then each supercluster's triangles
// (host/cpca/supercluster.h supercluster_triangles), bound only during draw_superclusters.
//
// Superclusters (docs/render.md; Sloan et al. 2003, section 5): clusters are given slots in
// supercluster order (supercluster s holds slots first_s .. first_s + n_s - 1, its clusters in
// increasing id); each vertex carries its cluster's slot. A third program reads one
// supercluster's constants per draw from a std140 block of S_max x the multi-pass block
// (S_max the largest supercluster), the cluster at slot first_s + i at vec4 i x BLOCK_VEC4S;
// vertices outside the supercluster output 0.
//
// Constants: ClusterConstants::values (clusters x terms x 3 x rows floats, render/cpu/shading.h),
// repacked into one GL_RGBA32F buffer texture (samplerBuffer, the single-pass layout: every
// cluster's constants are visible to every vertex), four constants per fetch:
//   diffuse (rows = 1): texel k terms + i holds (E[k][i][0][0], E[k][i][1][0], E[k][i][2][0], 0);
//   exit and incident: texel ((k terms + i) 3 + c) R4 + q holds rows 4q .. 4q+3 of E[k][i][c]
//   (zero past rows), R4 = ceil(rows / 4): 7 texels for 25 rows, 16 for 64, 25 for 100.
// (Four per fetch because the vertex shader's fetches dominate the draw: docs/render.md.) The
// texel count must not exceed GL_MAX_TEXTURE_BUFFER_SIZE (at least 65536 in GL 3.3;
// std::runtime_error otherwise). The multi-pass loop's uniform block holds one cluster's
// texels: 16 x terms x 3 x R4 bytes, at most GL_MAX_UNIFORM_BLOCK_SIZE (at least 16384; exit
// order 8 with n' = 16 needs 13,056); above it the multi-pass loop is unavailable
// (multipass_unavailable()) and the single pass still draws.
//
// The shader, per vertex p in cluster k with weights w:
//   e[c][r] = E[k][0][c][r] + sum_{i=1..max_pca} w^i E[k][i][c][r]   (float)
//   diffuse:  radiance[c] = e[c][0]
//   exit:     radiance[c] = sum_r y_r(v) e[c][r], v = (t.d, b.d, n.d), d = normalize(eye - x)
//   incident: radiance[c] = a_c sum_r u_r(v) e[c][r], u the lobe weights of render/cpu/lobe.h
//             (set_lobe: axis, Funk-Hecke factors, dipole weight, albedo, as uniforms)
// (v is not renormalised). With the uniform u_cluster >= 0 a vertex whose cluster id is not
// u_cluster outputs radiance 0 (multi-pass); u_cluster = -1 is the single pass. gl_Position is
// declared invariant, so every pass rasterises bit-identical depths. y is the SH of host/core/sh.h
// (z up, no Condon-Shortley phase, index l(l+1)+m) generated for the file's order
// (sh_glsl_source: the normalised associated-Legendre recurrence of host/core/sh.cpp unrolled, float),
// at the exit order for exit files and at the light order for incident files, which also
// evaluate its directional derivative. Terms above n'_k have zero constants and zero weights, so
// summing every term to max_pca is exact. Undefined for a vertex at the eye (d = 0).
#pragma once

#include <epoxy/gl.h>

#include <Eigen/Core>
#include <string>
#include <vector>

#include "host/io/cpca_file.h"
#include "render/cpu/lobe.h"
#include "render/cpu/renderer_limits.h"
#include "render/cpu/shading.h"
#include "render/gl/framebuffer.h"
#include "render/gl/gl_program.h"
#include "render/gl/sh_glsl.h"

namespace prt::gl {

// Where the supercluster program reads a draw's constants: the paper's per-draw constant block
// (a std140 uniform block holding the supercluster's clusters, within
// GL_MAX_UNIFORM_BLOCK_SIZE), or the single pass's buffer texture (every cluster's, no size
// limit per draw; the figures of both are in docs/render.md).
enum class SuperclusterConstants { UniformBlock, BufferTexture };

class CpcaRenderer {
 public:
  // Uploads the mesh, ids and weights of `file` and builds the programs.
  // InputError("cpca", ...) for an exit order above kMaxExitOrder, an incident file whose light
  // order is above render::kMaxIncidentOrder, max_pca above kMaxRendererPca, or a mesh without
  // frames. std::runtime_error for GL failures.
  explicit CpcaRenderer(const CpcaFile& file);
  ~CpcaRenderer();
  CpcaRenderer(const CpcaRenderer&) = delete;
  CpcaRenderer& operator=(const CpcaRenderer&) = delete;

  // Incident files: the run-time lobe (render/cpu/lobe.h) the shaders apply, kept until the next
  // call; needed before any draw or vertex_radiance_gpu (InternalError there otherwise).
  // InternalError for a file of another kind or a lobe of another order.
  void set_lobe(const render::IncidentLobe& lobe);

  // Why draw_multipass() cannot run here (empty when it can): one cluster's constants exceed
  // GL_MAX_UNIFORM_BLOCK_SIZE.
  const std::string& multipass_unavailable() const { return multipass_unavailable_; }

  // Uploads the constants into the buffer texture. InternalError when their sizes disagree
  // with the file (clusters, terms = max_pca + 1, rows, values.size()).
  void upload_constants(const render::ClusterConstants& constants);

  // The vertex shader's radiance of every vertex towards `eye` (world position), read back
  // with transform feedback (GL_RASTERIZER_DISCARD, GL_POINTS over all vertices): V x 3 floats.
  // Uploads `constants` first. Leaves GL_RASTERIZER_DISCARD disabled.
  std::vector<float> vertex_radiance_gpu(const render::ClusterConstants& constants,
                                         const Eigen::Vector3d& eye);

  // Single-pass draw of the triangles with the last uploaded constants into the bound
  // framebuffer; view_projection maps the frame (frame_exponent()) to clip space. Colour = radiance.
  // Uses the caller's depth, blend and mask state.
  void draw(const Eigen::Vector3d& eye, const Eigen::Matrix4f& view_projection);

  // The paper's draw loop (docs/render.md) into the bound framebuffer, whose colour and depth
  // the caller has cleared: 1. every triangle into the depth buffer only (colour writes off,
  // GL_LESS); 2. colour writes on, depth writes off, GL_EQUAL, blending GL_ONE + GL_ONE; for
  // each cluster k, u_cluster = k, cluster k's constants bound as the pass's std140 uniform
  // block (the same vec4 layout as the buffer texture, one cluster per block, bound with
  // glBindBufferRange from one uniform buffer filled by upload_constants) and its triangle
  // range. A second program (same attributes, invariant gl_Position) reads the block; vertices
  // outside cluster k output 0 without reading it. Equals draw() with GL_LESS depth up
  // to float rounding of the sum (Gouraud interpolation is linear). Leaves depth test enabled
  // with GL_LESS, depth and colour writes on, blending disabled. std::runtime_error when
  // multipass_unavailable() is not empty.
  void draw_multipass(const Eigen::Vector3d& eye, const Eigen::Matrix4f& view_projection);

  // Per-vertex colours: draws every triangle with the given V x 3 linear RGB per vertex
  // (uploaded now into attribute location 9, Gouraud-interpolated) into the bound framebuffer,
  // with the caller's depth, blend and mask state; gl_Position as in draw(). The path of the
  // viewer's CPU-evaluated modes (uncompressed, unshadowed) and false-colour modes (clusters,
  // error). InternalError when rgb.size() != 3 V.
  void draw_colours(const std::vector<float>& rgb, const Eigen::Matrix4f& view_projection);

  // Superclusters: of_cluster holds each cluster's supercluster id (K entries, every id below
  // S = max + 1 used). Builds the supercluster program, the slot attribute and the triangle
  // ranges, replacing earlier ones. Returns why it cannot draw them (empty when it can): the
  // largest supercluster's constants exceed GL_MAX_UNIFORM_BLOCK_SIZE (the message gives both
  // and max_clusters_per_draw()); nothing is changed then. InternalError for ids that are not
  // such a grouping. Call upload_constants afterwards. With BufferTexture there is no block and
  // no limit.
  std::string set_superclusters(const std::vector<std::uint32_t>& of_cluster,
                                SuperclusterConstants source = SuperclusterConstants::UniformBlock);
  SuperclusterConstants supercluster_constants() const {
    return super_texture_ ? SuperclusterConstants::BufferTexture
                          : SuperclusterConstants::UniformBlock;
  }
  bool has_superclusters() const { return super_program_ != 0; }
  // The most clusters whose constants fit one uniform block of this GL (0 when not even one).
  std::size_t max_clusters_per_draw() const;
  // The superclustered draw loop: the depth pass of draw_multipass, then per supercluster s
  // (u_first_slot, u_slot_count, its block bound with glBindBufferRange) one additive GL_EQUAL
  // draw of its triangles. Same state contract as draw_multipass. InternalError without
  // set_superclusters or constants.
  void draw_superclusters(const Eigen::Vector3d& eye, const Eigen::Matrix4f& view_projection);
  std::size_t superclusters() const { return super_count_.size(); }
  std::size_t supercluster_triangles(std::size_t s) const { return super_count_.at(s); }
  // Sum of the superclusters' triangle counts (the colour passes' triangles).
  std::size_t supercluster_triangles_drawn() const;

  // Sum over clusters of their triangle counts / triangle count (>= 1); 1 without triangles.
  double overdraw() const;
  // Triangles with at least one vertex in cluster k (k < clusters()).
  std::size_t cluster_triangles(std::size_t k) const { return cluster_count_.at(k); }
  std::size_t clusters() const { return clusters_; }
  std::size_t triangles() const { return triangles_; }

  GLuint program() const { return program_; }
  const std::string& vertex_source() const { return vertex_source_; }
  std::size_t vertices() const { return vertices_; }
  // The renderer's frame: world positions times 2^frame_exponent() (host/mesh/mesh_scale.h
  // range_exponent: 0, the world itself, for every mesh whose largest coordinate lies in
  // [2^-20, 2^20]), so that GL's float arithmetic neither overflows nor underflows at any scale.
  // Eyes are given in world coordinates; view_projection matrices map this frame to clip space.
  int frame_exponent() const { return frame_exponent_; }

 private:
  void release();  // deletes every GL object (idempotent)
  void bind_common(const Eigen::Vector3d& eye, const Eigen::Matrix4f& view_projection);
  void set_lobe_uniforms(GLuint program) const;  // incident files; no-op otherwise
  void set_eye(GLuint program, const Eigen::Vector3d& eye) const;  // u_eye, in the frame
  // glUseProgram(program) with its lobe (incident files), eye and view_projection uniforms.
  void use_program(GLuint program, const Eigen::Vector3d& eye,
                   const Eigen::Matrix4f& view_projection) const;
  // The loops' shared state: the depth pass over every triangle (u_depth_only = 1, colour
  // writes off, GL_LESS), then colour on, depth writes off, GL_EQUAL, additive blending;
  // end_additive restores depth writes, GL_LESS, no blending and unbinds uniform binding 0.
  void depth_pass_then_additive(GLint depth_only_location) const;
  void end_additive() const;

  int frame_exponent_ = 0;
  std::size_t vertices_ = 0, triangles_ = 0, clusters_ = 0;
  TransferKind kind_ = TransferKind::Diffuse;
  int sh_order_ = 0;  // exit order (exit), light order (incident), unused for diffuse
  int terms_ = 1, rows_ = 1, weight_vec4s_ = 0;
  render::IncidentLobe lobe_;
  bool have_lobe_ = false;
  std::string multipass_unavailable_;
  std::string vertex_source_;
  GLuint program_ = 0, vao_ = 0, index_buffer_ = 0;
  std::vector<GLuint> buffers_;  // attribute VBOs
  GLuint constants_buffer_ = 0, constants_texture_ = 0, feedback_buffer_ = 0;
  GLuint colour_program_ = 0, colour_buffer_ = 0;
  std::vector<float> packed_;  // the constants in texel layout (reused between frames)
  // The multi-pass program and its per-cluster uniform blocks (one buffer, k at k stride).
  GLuint multipass_program_ = 0, uniform_buffer_ = 0;
  std::size_t block_bytes_ = 0, block_stride_ = 0;
  std::vector<float> staged_;
  std::string multipass_source_;
  bool have_constants_ = false;
  // Per cluster: first triangle (in triangles, after the triangles_ of the full list) and count.
  std::vector<std::size_t> cluster_first_, cluster_count_;
  // Superclusters: program, index buffer, slot VBO, uniform buffer (one region per
  // supercluster, region_stride apart), per supercluster its first slot, slot count, first
  // triangle and triangle count; the cluster at each slot; the largest supercluster.
  GLuint super_program_ = 0, super_index_buffer_ = 0, slot_buffer_ = 0, super_uniform_ = 0;
  std::vector<std::size_t> super_first_slot_, super_slots_, super_first_, super_count_;
  std::vector<std::uint32_t> cluster_of_slot_;
  std::size_t super_max_ = 0, super_region_stride_ = 0;
  bool super_texture_ = false;
  std::vector<float> super_staged_;
  int max_block_bytes_ = 0;
  std::vector<std::uint32_t> assignment_, full_indices_;  // the file's ids and triangles
};

// An offscreen render target: a framebuffer with an RGBA32F colour texture and a 24-bit depth
// renderbuffer of width x height (both > 0; std::runtime_error when incomplete).
class OffscreenTarget {
 public:
  OffscreenTarget(int width, int height);
  OffscreenTarget(const OffscreenTarget&) = delete;
  OffscreenTarget& operator=(const OffscreenTarget&) = delete;

  // Binds the framebuffer and sets the viewport to its size.
  void bind() const;
  // Binds, then clears colour to 0 and depth to 1.
  void clear() const;
  // The colour texture's RGB as floats, width x height x 3, rows bottom to top (GL order).
  // Leaves this framebuffer bound.
  std::vector<float> read_rgb() const;

  int width() const { return fb_.width(); }
  int height() const { return fb_.height(); }
  GLuint framebuffer() const { return fb_.id(); }
  GLuint colour_texture() const { return fb_.colour(); }

 private:
  Framebuffer fb_;
};

// Column-major camera matrices in the conventions of gluPerspective / gluLookAt: fovy in
// radians, near and far > 0; up not parallel to target - eye.
Eigen::Matrix4f perspective(float fovy, float aspect, float near, float far);
Eigen::Matrix4f look_at(const Eigen::Vector3f& eye, const Eigen::Vector3f& target,
                        const Eigen::Vector3f& up);

}  // namespace prt::gl

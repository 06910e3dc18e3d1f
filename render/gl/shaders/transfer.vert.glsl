// The transfer vertex shader (gl_renderer.cpp vertex_shader): per vertex the CPCA
// reconstruction of its cluster's constants, dotted with the view's SH (exit), the run-time
// lobe's weights (incident) or nothing (diffuse). gl_renderer.cpp prepends `#version 330 core`
// and the defines TERMS (1 + PCA vectors), ROWS (1, or the exit or light order squared),
// SH_ORDER, WEIGHT_VEC4S, and, when set, UNIFORM_BLOCK with BLOCK_VEC4S (multi-pass: one
// cluster's constants in a std140 block), SUPER_CLUSTERS (with UNIFORM_BLOCK: the block holds
// the constants of up to SUPER_CLUSTERS clusters of one supercluster, BLOCK_VEC4S each, in slot
// order; without it the buffer texture is read, by cluster id) and INCIDENT; it replaces the marker line below with the generated SH evaluation
// (generate_sh_glsl) for ROWS > 1.
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec3 a_tangent;
layout(location = 3) in vec3 a_bitangent;
layout(location = 4) in uint a_cluster;
layout(location = 11) in vec3 a_albedo;  // the vertex's own albedo alpha_p (kAlbedoLocation)
#if WEIGHT_VEC4S > 0
layout(location = 5) in vec4 a_weights[WEIGHT_VEC4S];
#endif
#if defined(UNIFORM_BLOCK) && defined(SUPER_CLUSTERS)
// The draw's supercluster: slots u_first_slot .. u_first_slot + u_slot_count - 1.
layout(location = 10) in uint a_slot;
layout(std140) uniform ClusterConstants { vec4 u_block[BLOCK_VEC4S * SUPER_CLUSTERS]; };
uniform int u_first_slot;
uniform int u_slot_count;
#define CLUSTER_INDEX (int(a_slot) - u_first_slot)
#define FETCH(j) u_block[base + (j)]
#elif defined(SUPER_CLUSTERS)
// The draw's supercluster, constants from the buffer texture (every cluster's, by id).
layout(location = 10) in uint a_slot;
uniform samplerBuffer u_constants;
uniform int u_first_slot;
uniform int u_slot_count;
#define CLUSTER_INDEX int(a_cluster)
#define FETCH(j) texelFetch(u_constants, base + (j))
#elif defined(UNIFORM_BLOCK)
layout(std140) uniform ClusterConstants { vec4 u_block[BLOCK_VEC4S]; };  // cluster u_cluster
#define FETCH(j) u_block[j]
#define CLUSTER_INDEX int(a_cluster)
#else
#define CLUSTER_INDEX int(a_cluster)
uniform samplerBuffer u_constants;  // GL_RGBA32F, layout in gl_renderer.h
#define FETCH(j) texelFetch(u_constants, base + (j))
#endif
uniform vec3 u_eye;
uniform mat4 u_view_projection;
uniform int u_cluster;  // -1: every vertex; k >= 0: vertices outside cluster k output 0
uniform int u_depth_only;  // 1: the multi-pass loop's depth pass, radiance not computed (0)
#ifdef INCIDENT
// The run-time lobe (render/cpu/lobe.h): axis, Funk-Hecke factors g_l, dipole weight, albedo.
uniform int u_lobe_mirror;
uniform float u_lobe_g[SH_ORDER];
uniform float u_lobe_dipole;
uniform vec3 u_albedo;
#endif
out vec3 v_radiance;
invariant gl_Position;
// @sh_functions@
void main() {
  gl_Position = u_view_projection * vec4(a_position, 1.0);
  v_radiance = vec3(0.0);
  // Only vertices that contribute to this pass pay for the sum (a per-cluster pass also draws
  // the vertices of other clusters that share its triangles; the depth pass needs no colour).
  if (u_depth_only != 0 || (u_cluster >= 0 && int(a_cluster) != u_cluster)) return;
#ifdef SUPER_CLUSTERS
  if (int(a_slot) < u_first_slot || int(a_slot) >= u_first_slot + u_slot_count) return;
#endif
  // w[0] = 1 multiplies the mean's constants; w[i] = w^i for the PCA terms.
  float w[TERMS];
  w[0] = 1.0;
#if WEIGHT_VEC4S > 0
  for (int j = 0; j < WEIGHT_VEC4S; ++j) {
    for (int e = 0; e < 4; ++e) {
      int i = 4 * j + e + 1;
      if (i < TERMS) w[i] = a_weights[j][e];
    }
  }
#endif
  vec3 radiance = vec3(0.0);
#if ROWS == 1
  // One RGBA32F texel per (cluster, term): the three channels' constants and a zero.
  int base = CLUSTER_INDEX * TERMS;
  vec4 e = vec4(0.0);
  for (int i = 0; i < TERMS; ++i) e += w[i] * FETCH(i);
  radiance = e.rgb;
#else
  // R4 texels per (cluster, term, channel): the ROWS constants, zero-padded to 4 R4.
  const int R4 = (ROWS + 3) / 4;
  int base = CLUSTER_INDEX * (TERMS * 3 * R4);
  vec3 d = normalize(u_eye - a_position);
  vec3 v = vec3(dot(a_tangent, d), dot(a_bitangent, d), dot(a_normal, d));
  // Below the horizon: the horizon direction of the same azimuth (render/cpu/shading.h
  // horizon_view).
  if (v.z < 0.0) {
    float r = length(v.xy);
    v = r > 0.0 ? vec3(v.xy / r, 0.0) : vec3(1.0, 0.0, 0.0);
  }
  float y[ROWS];
#ifdef INCIDENT
  // u_j = g_l (a_z y_j(a) + dipole (w . grad y_j)(a)), a the lobe axis, w = e_z - a_z a.
  vec3 axis = u_lobe_mirror != 0 ? vec3(-v.x, -v.y, v.z) : vec3(0.0, 0.0, 1.0);
  float dy[ROWS];
  sh_evaluate_dw(axis, vec3(0.0, 0.0, 1.0) - axis.z * axis, y, dy);
  for (int l = 0; l < SH_ORDER; ++l)
    for (int j = l * l; j < (l + 1) * (l + 1); ++j)
      y[j] = u_lobe_g[l] * (axis.z * y[j] + u_lobe_dipole * dy[j]);
#else
  sh_evaluate(v, y);
#endif
  vec4 y4[R4];
  for (int q = 0; q < R4; ++q)
    for (int e = 0; e < 4; ++e) y4[q][e] = 4 * q + e < ROWS ? y[4 * q + e] : 0.0;
  for (int c = 0; c < 3; ++c) {
    float sum = 0.0;
    for (int q = 0; q < R4; ++q) {
      vec4 e = vec4(0.0);
      for (int i = 0; i < TERMS; ++i) e += w[i] * FETCH((i * 3 + c) * R4 + q);
      sum += dot(y4[q], e);
    }
    radiance[c] = sum;
  }
#ifdef INCIDENT
  radiance *= u_albedo;
#endif
#endif
  v_radiance = radiance * a_albedo;
}

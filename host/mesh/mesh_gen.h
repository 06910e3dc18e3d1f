// Meshes the project makes itself: test shapes with known answers (closed, outward-facing,
// known vertex counts and Euler characteristics) and the ground-plus-occluder scene whose
// visible solid angle has a closed form. All are centred on the origin with +z up (host/core/sh.h),
// counter-clockwise seen from outside (host/mesh/mesh.h), and have no frames (see mesh_frames.h).
#pragma once
#include "host/mesh/mesh.h"

#include <string>
#include <vector>

namespace prt {

// Icosphere: the regular icosahedron, each triangle split into 4 `subdivisions` times with the
// new vertices pushed onto the sphere. 10 * 4^s + 2 vertices, 20 * 4^s triangles, closed,
// genus 0. Every vertex is at distance `radius` from the origin (to float rounding), so its
// exact normal is its position / radius. InputError unless 0 <= subdivisions <= 9 (9 gives
// 2.6 million vertices) and radius > 0.
Mesh make_sphere(int subdivisions, float radius = 1.0f);

// Axis-aligned box [-h, h] (h = half_extents), each face a segments x segments grid of quads
// split into two triangles, vertices shared along edges and corners so that the box is closed:
// 6 n^2 + 2 vertices, 12 n^2 triangles. InputError unless segments >= 1 and h > 0.
Mesh make_box(const Eigen::Vector3f& half_extents = Eigen::Vector3f::Ones(), int segments = 8);

// Torus around the z axis: centre circle of radius `major_radius` in the xy-plane, tube of
// radius `minor_radius`. Vertex (i, j) is at angle phi = 2 pi i / major_segments around z and
// theta = 2 pi j / minor_segments around the tube:
//   ((R + r cos theta) cos phi, (R + r cos theta) sin phi, r sin theta).
// U * V vertices, 2 U V triangles, closed, genus 1 (V - E + F = 0). InputError unless
// 0 < minor_radius < major_radius and major_segments, minor_segments >= 3.
Mesh make_torus(float major_radius = 1.0f, float minor_radius = 0.4f, int major_segments = 64,
                int minor_segments = 32);

// The visibility test scene: a ground square and, above it, a parallel square occluder.
//  - Ground: z = 0, [-G, G]^2 (G = ground_half_size), facing +z, a ground_segments^2 grid of
//    quads (two triangles each); with an even segment count there is a vertex at the origin.
//  - Occluder: a zero-thickness square at z = occluder_height (h), [-a, a]^2
//    (a = occluder_half_size), facing -z (towards the ground), an occluder_segments^2 grid.
// Two components, each open (4 * segments boundary edges each): the only validation issue is
// "boundary-edge". Defaults: G = 4, a = 1, h = 1, so from the origin the occluder covers
// 2 pi / 3 sr, a third of the hemisphere (see plane_occluder_solid_angle).
struct PlaneOccluderParams {
  float ground_half_size = 4.0f;
  int ground_segments = 32;
  float occluder_half_size = 1.0f;
  float occluder_height = 1.0f;
  int occluder_segments = 8;
};
// InputError unless sizes and height are > 0 and segment counts >= 1.
Mesh make_plane_occluder(const PlaneOccluderParams& params = {});

// Solid angle (sr) the occluder subtends at ground point (x, y, 0), from the corner formula
// for a rectangle [0, u] x [0, v] at height h above the viewpoint,
//     S(u, v) = atan(u v / (h sqrt(h^2 + u^2 + v^2))),
// which is odd in u and v, so any rectangle follows by inclusion-exclusion over its corners.
// Exact for any ground point (the occluder's plane is above every one).
double plane_occluder_solid_angle(const PlaneOccluderParams& params, double x, double y);

// Cosine-weighted (projected) solid angle of the occluder at ground point (x, y, 0), i.e. the
// integral over the occluded directions s of s_z ds; pi minus it is the unoccluded part of the
// cosine integral (what diffuse transfer t_0 sees). Corner formula: pi times the view factor from
// a differential area to a parallel rectangle with a corner above it,
//     P(u, v) = (X / sqrt(1 + X^2) atan(Y / sqrt(1 + X^2)) + Y / sqrt(1 + Y^2) atan(X / sqrt(1 + Y^2))) / 2,
// X = u / h, Y = v / h, again odd in u and v.
double plane_occluder_projected_solid_angle(const PlaneOccluderParams& params, double x, double y);

// A generated mesh by name with defaults: "sphere" (make_sphere(4): 2562 vertices), "box"
// (unit half extents, 16 segments: 1538 vertices), "plane_occluder" (default params: 1089 + 81
// vertices), "torus" (defaults: 2048 vertices). InputError listing the kinds otherwise.
Mesh make_mesh(const std::string& kind);

// A flat disc of `radius` in z = 0 facing +z: a centre vertex and `rings` rings, ring k (k =
// 1..rings) of 6k vertices at radius k / rings, neighbouring rings stitched by angle, so every
// triangle has edges near radius / rings: 1 + 3 rings (rings + 1) vertices, 6 rings^2
// triangles. InputError unless rings >= 1 and radius > 0.
Mesh make_disc(float radius, int rings);

// `mesh` standing on a ground disc, one mesh (the disc's vertices and triangles after the
// mesh's), so that a bake gives the ground the mesh's contact shadow and their light bounces
// between them. Up axis `up` ('x', 'y' or 'z'): the disc lies in the plane through the mesh's
// lowest point along it, centred under the middle of its bounding box, with a radius of
// `radius_factor` times the box's largest horizontal half-extent, facing +up, made of `rings`
// rings (make_disc). InputError for an empty mesh, an unknown axis, radius_factor <= 0 or
// rings < 1; no frames (compute_frames after).
Mesh on_ground_disc(const Mesh& mesh, char up, float radius_factor, int rings);
// The names make_mesh accepts, in the order above.
const std::vector<std::string>& mesh_kinds();

}  // namespace prt

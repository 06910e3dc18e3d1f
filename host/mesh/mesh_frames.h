// Per-vertex shading frames: normal, tangent, bitangent.
//
// Normals are angle-weighted (Thurmer and Wuthrich, "Computing vertex normals from polygonal
// facets", Journal of Graphics Tools 3(1), 1998): each incident triangle adds its unit normal
// times its interior angle at the vertex. Unlike area weighting, the result does not change when
// a flat region is triangulated differently, and unlike uniform weighting it does not lean
// towards finely tessellated sides. Degenerate triangles (host/mesh/mesh_validate.h's rule) add
// nothing. A vertex whose sum still vanishes (only degenerate triangles, or faces that cancel
// exactly, as in a two-sided sheet) takes the normal of its largest incident triangle, or +z when
// it has none.
//
// Tangents come from projecting a fixed reference axis, +z (the project's up axis, host/core/sh.h),
// onto each vertex's tangent plane:
//     t = normalize(z - (z . n) n),   b = n x t,
// so (t, b, n) is right-handed and orthonormal, t points "uphill" along the surface, and the
// frame is a smooth function of the normal alone: wherever the normals are continuous, so are
// the tangents, except near n = +z and n = -z.
// Singular set: a continuous tangent field on a closed surface of genus != 1 must vanish
// somewhere (Poincare-Hopf; the hairy-ball theorem on a sphere), and a field that depends only
// on the normal is singular wherever the normal is +-z. Where |n x z| < kPoleSine the tangent is
// taken from +x instead (t = normalize(x - (x . n) n); exactly x on an upward or downward flat
// face), so the frame is always defined, but it jumps across the small circles |n x z| = kPoleSine.
// On a sphere that is two points (the poles, within 1e-6 rad); on a torus lying on the xy-plane
// it is its top and bottom circles; on a box with z-aligned faces it is the top and bottom faces,
// which get a constant, well-defined tangent (+x) and meet the sides at sharp edges anyway.
// The choice matters only for anisotropic BRDFs, whose highlight then runs along the z meridians.
#pragma once
#include "host/mesh/mesh.h"

namespace prt {

// Below this |n x z| the tangent comes from +x (see above): at 1e-6 the projection
// z - (z.n) n, computed in double, still has ~10 correct digits of direction.
inline constexpr double kPoleSine = 1e-6;

// Fills mesh.normals, tangents and bitangents (each of positions.size()), replacing any there.
// Every vector is unit length; (tangent, bitangent, normal) is right-handed and orthonormal to
// within float rounding. Vertices used by no triangle get the frame of normal +z.
// Precondition: triangle indices < positions.size() (InternalError otherwise). O(V + F).
void compute_frames(Mesh& mesh);

// Reverses every triangle's winding, so its front (and with it the vertex normals) turns round;
// recomputes the frames when the mesh had them (`prt bake --flip`, for a mesh whose faces face
// inward).
void flip_winding(Mesh& mesh);

// The angle-weighted vertex normals alone (same rules as compute_frames).
std::vector<Eigen::Vector3f> vertex_normals(const Mesh& mesh);

// The tangent compute_frames assigns to a unit normal n (the rule above); the bitangent is
// n.cross(tangent). For frames at points that are not vertices (ray hits), so that they agree.
Eigen::Vector3f tangent_for_normal(const Eigen::Vector3f& n);

}  // namespace prt

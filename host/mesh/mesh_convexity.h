// A proof that a mesh cannot shadow itself: when it holds, no ray leaving any vertex into the
// hemisphere above its shading normal can hit the mesh, so a bake may skip the shadow rays
// (prt bake --auto, host/pipeline/bake_auto.cpp) without changing the result.
//
// The property wanted is global: every vertex's tangent plane (shading normal n_v, the plane
// whose upper hemisphere the bake samples) leaves the whole mesh on or below it,
//     max_u n_v . (p_u - p_v) <= tol   for every vertex v.
// Evaluated directly that is O(V^2); through the support function of a convex hull it needs a
// hull. Instead this proves it from local conditions, O(V + F log F) (a sort of the half-edges;
// everything else is one pass):
//   1. Welded: vertices at the same position are one point (OBJ files split vertices along UV
//      and normal seams); every vertex is on a triangle; no triangle has zero area or two
//      welded-equal corners.
//   2. Closed and consistently oriented: every edge has exactly two triangles, which traverse
//      it in opposite directions.
//   3. Every vertex's triangles form one fan around it (no two cones touching at a vertex).
//   4. Connected (one component), and V - E + F = 2 (a topological sphere).
//   5. Every edge is convex: the far vertex of each triangle is on or below the plane of the
//      triangle across the edge (distance <= tol).
//   6. Every vertex's fan is a height field over its tangent plane, winding once: with m the
//      vertex's angle-weighted geometric normal, every triangle of the fan faces m
//      (n_f . m > 0) and the fan's projection onto the plane orthogonal to m turns once around
//      the vertex (the sum of the projected corner angles is 2 pi, not a multiple of it).
//   7. Every vertex's tangent plane holds its one-ring below it: n_v . (p_u - p_v) <= tol for
//      every neighbour u (at every copy of a welded vertex, with that copy's normal).
// Why that suffices: 6 makes the fan at v the graph of a continuous piecewise-linear function
// over the plane orthogonal to m, homogeneous of degree one; 5 makes that function concave
// across each edge, hence concave (a piecewise-linear function is concave iff it is concave
// across every crease), so the surface is locally convex at every vertex, and by 5 at every
// edge and face. A closed, connected surface that is locally convex at every point bounds a
// convex body (Hadamard; for immersed polyhedral surfaces van Heijenoort, "On locally convex
// manifolds", Comm. Pure Appl. Math. 5, 1952); a plane that supports a convex body locally
// (7, with 6's concavity: the whole fan is below the plane when its edges are) supports it
// globally. So every vertex's tangent plane has the whole mesh on or below it, and a ray
// leaving above it moves away from the body. A convex mesh whose normals lean outside their
// normal cones fails 7 (its tangent planes do cut the mesh), and is rightly reported.
//
// Tolerance: tol = kConvexityTolerance x the bounding-box diagonal, so that faces that are
// flat up to float rounding of the coordinates (a box read from a text file) count as flat.
// It is applied per edge and per vertex: a concavity shallower than tol at every edge (a dent
// of curvature radius R tessellated with edges shorter than about sqrt(2 R tol)) is not seen,
// and a ray it could block leaves within about tol / (edge length) of the surface. For
// tol = 1e-6 diagonal and R = 0.01 diagonal those edges are 1.4e-4 of the diagonal, a mesh
// of tens of millions of triangles.
//
// Conservative: a mesh that fails is not necessarily shadowed (two convex parts far apart; a
// convex mesh with unwelded seams of distinct positions; a needle vertex whose normal cone is
// wider than 90 degrees around m); failing only costs the shadow rays.
#pragma once

#include <string>

#include "host/mesh/mesh.h"

namespace prt {

// The relative tolerance of conditions 5 and 7, times the bounding-box diagonal.
inline constexpr double kConvexityTolerance = 1e-6;

struct SelfShadowProof {
  bool proven = false;  // the mesh cannot shadow itself (conditions 1-7 hold)
  // When proven: what was proven, in one sentence. Otherwise the first condition that failed,
  // with where (vertex or triangle indices of the input, and the amount for 5 and 7).
  std::string reason;
};

// Checks conditions 1-7 on `mesh` with its shading normals (mesh.normals, unit). Never throws
// for a valid mesh; a mesh without triangles is not proven. Preconditions (InternalError
// otherwise): normals.size() == positions.size(), triangle indices < positions.size().
SelfShadowProof prove_no_self_shadowing(const Mesh& mesh);

}  // namespace prt

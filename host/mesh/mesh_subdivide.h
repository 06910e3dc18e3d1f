// Uniform subdivision through OpenMesh (OpenMesh/Tools/Subdivider/Uniform): more vertices for the
// per-vertex transfer to live on (docs/architecture.md).
//
// One step splits every edge at a new vertex and every triangle into four:
//     V' = V + E,   E' = 2E + 3F,   F' = 4F,
// so V - E + F (the Euler characteristic) is preserved, and the vertex count after any number of
// steps is known in advance.
//  - Loop (Loop 1987, approximating): smooth, shrinks the surface slightly; boundary edges and
//    vertices use the cubic B-spline curve rules (OpenMesh's LoopT), so open meshes keep their
//    holes' outlines smooth.
//  - Butterfly (the modified butterfly of Zorin, Schroder and Sweldens 1996, interpolating):
//    original vertices stay where they are; boundaries use the 4-point rule
//    (OpenMesh's ModifiedButterflyT).
// Original vertices keep their indices (new ones are appended), so per-vertex data of the input
// still indexes the first V vertices of the output (Loop moves them, Butterfly does not).
// Frames are not carried over: call compute_frames on the result.
//
// OpenMesh's halfedge mesh rejects faces that would make an edge non-manifold or inconsistently
// oriented (and some around non-manifold vertices). Rather than lose them, each rejected face is
// detached: given its own copies of its vertices (except those no other face uses) and
// subdivided as a separate patch. The
// count is reported in SubdivisionStats::detached_faces; cracks can open along those faces, so
// a mesh meant for baking should be repaired instead (validation reports the causes).
#pragma once
#include "host/mesh/mesh.h"

#include <cstddef>
#include <string>

namespace prt {

enum class SubdivisionScheme { Loop, Butterfly };

// "loop" or "butterfly" (case-sensitive); InputError naming both otherwise.
SubdivisionScheme parse_subdivision_scheme(const std::string& name);
const char* to_string(SubdivisionScheme scheme);

struct SubdivisionStats {
  std::size_t steps = 0;
  std::size_t vertices_before = 0, vertices_after = 0;
  std::size_t triangles_before = 0, triangles_after = 0;
  std::size_t detached_faces = 0;  // see above; 0 for a manifold, consistently oriented mesh
};

// Larger results are refused before any work (InputError): 32-bit indices would still hold
// them, but subdivision needs about 260 bytes per resulting vertex (OpenMesh's halfedge mesh plus
// the result; docs/bake.md, Memory), so the limit is about 5 GB. PRT meshes are 10^4 to 10^6
// vertices.
inline constexpr std::size_t kMaxSubdividedVertices = 20'000'000;

// A mesh with a per-vertex albedo (Mesh::albedo) is refused by both functions below
// (InputError::value("subdivide_to", ...)): the new vertices would have none.

// Exactly `steps` uniform steps. steps == 0 returns a copy without frames.
// Throws InputError when the result would exceed kMaxSubdividedVertices, or (Butterfly only)
// when an interior vertex has fewer than 3 neighbours, which the butterfly stencils cannot
// handle. Precondition: triangle indices < positions.size() (InternalError).
Mesh subdivide(const Mesh& mesh, std::size_t steps, SubdivisionScheme scheme,
               SubdivisionStats* stats = nullptr);

// The fewest uniform steps that bring the vertex count to at least target_vertices (none when
// the mesh already has that many), then as subdivide(). The step count is in stats->steps.
// Same errors as subdivide(); the vertex limit applies to the predicted result.
Mesh subdivide_to(const Mesh& mesh, std::size_t target_vertices, SubdivisionScheme scheme,
                  SubdivisionStats* stats = nullptr);

}  // namespace prt

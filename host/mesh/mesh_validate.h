// Mesh validation: what is wrong with a polygon soup, with counts, before it becomes a Mesh.
//
// Validation works on the soup exactly as the file has it (host/mesh/mesh_io.cpp records it through
// an OpenMesh importer that keeps every face, so faces OpenMesh's own halfedge mesh would reject
// are still seen and still kept). It never throws for bad data: every problem becomes an issue
// with a stable code, a severity and a count, and the caller decides (load_mesh throws on fatal).
//
// Issue codes. Fatal: the data cannot become a usable mesh.
//   unreadable            file missing or unreadable (set by host/mesh/mesh_io.cpp)
//   unknown-format        extension not one of obj, ply, off, stl, gltf, glb (host/mesh/mesh_io.cpp)
//   unsupported-feature   a glTF feature prt does not read: compression, points or lines,
//                         several meshes, sparse accessors, ... (host/mesh/mesh_gltf.h)
//   truncated             the file ends before the records its header declares (host/mesh/mesh_io.cpp)
//   malformed             a record that cannot be parsed (host/mesh/mesh_io.cpp)
//   empty                 no vertices or no faces
//   non-finite-coordinate a vertex coordinate is NaN or infinite         (count: vertices)
//   index-out-of-range    a face refers to a vertex that does not exist   (count: faces)
//   no-valid-face         every face is degenerate
//   too-large             more vertices than 32-bit triangle indices can address
//   reader-mismatch       OpenMesh's reader returned other records than the file holds (for
//                         example an OFF file with comment lines, which OpenMesh 9.0 misreads);
//                         the soup cannot be trusted (host/mesh/mesh_io.cpp)
// Warning: loading continues; the fix named in brackets is applied by build_mesh.
//   instanced-mesh        a glTF mesh placed by several nodes: read once, untransformed
//                         (host/mesh/mesh_gltf.h)                        (count: nodes)
//   degenerate-face       fewer than 3 distinct vertices, or zero area    (count: faces) [dropped]
//   unreferenced-vertex   used by no kept face                            (count: vertices) [dropped]
//   coincident-vertices   same position as another used vertex: an unwelded seam, which lets
//                         rays leak through                                (count: vertices)
//   non-manifold-edge     an edge shared by more than two faces           (count: edges)
//   non-manifold-vertex   the faces around a vertex form more than one fan ("bowtie")
//   inconsistent-orientation  an edge shared by exactly two faces that traverse it in the same
//                         direction: neighbours disagree on which side is outside (count: edges).
//                         Such an edge is also non-manifold for a halfedge structure (OpenMesh's
//                         add_face rejects it as a "complex edge"); it is reported once, here.
//   boundary-edge         an edge used by one face: the mesh is open      (count: edges)
//   inward-facing         a closed, consistently oriented component with negative signed
//                         volume: its faces are clockwise seen from outside (count: components).
//                         The inner wall of a hollow solid is legitimately negative; it is
//                         reported anyway, as a warning.
#pragma once
#include "host/mesh/mesh.h"

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace prt {

// A polygon soup exactly as a file stores it: 0-based vertex indices as written (possibly
// negative or out of range) and polygons of any size (possibly fewer than 3 vertices).
struct PolygonSoup {
  std::vector<Eigen::Vector3f> positions;
  std::vector<std::vector<std::int64_t>> faces;
};

enum class Severity { Warning, Fatal };

struct ValidationIssue {
  std::string code;  // one of the codes listed at the top of this header
  Severity severity;
  std::size_t count;    // how many vertices / faces / edges / components have the problem
  std::string message;  // one sentence, without the file name (the caller prefixes it)
};

struct ValidationReport {
  std::size_t vertices = 0, faces = 0;  // as read from the file, before any repair
  std::size_t non_finite_vertices = 0;
  std::size_t out_of_range_faces = 0;
  std::size_t degenerate_faces = 0;       // dropped
  std::size_t unreferenced_vertices = 0;  // dropped
  std::size_t coincident_vertices = 0;
  std::size_t polygons = 0;   // kept faces with more than 3 vertices (triangulated)
  std::size_t triangles = 0;  // triangles of the mesh build_mesh makes
  std::size_t edges = 0;      // distinct undirected edges of the kept faces
  std::size_t boundary_edges = 0, non_manifold_edges = 0, inconsistent_edges = 0;
  std::size_t non_manifold_vertices = 0;
  std::size_t components = 0;         // connected by shared vertices
  std::size_t closed_components = 0;  // every edge shared by exactly two faces
  std::size_t inward_components = 0;
  bool closed = false;  // every kept edge has exactly two faces
  // Sum of the signed volumes of the closed, consistently oriented components; positive when
  // they face outward. 0 when there is none.
  double signed_volume = 0.0;
  std::vector<ValidationIssue> issues;  // fatal issues first, then warnings, in code order

  bool has_fatal() const;
  bool has_warnings() const;
  const ValidationIssue* find(std::string_view code) const;  // nullptr when absent
  bool has(std::string_view code) const { return find(code) != nullptr; }
  // The fatal issues' messages joined by "; " (empty when none): the text of load_mesh's error.
  std::string fatal_message() const;
  // Multi-line human-readable summary: counts, then one line per issue.
  std::string summary() const;
  void add(std::string code, Severity severity, std::size_t count, std::string message);
};

// A face is degenerate when twice its area is at most kDegenerateSine * (longest edge)^2, i.e.
// when its height above its longest edge is below float resolution relative to that edge
// (FLT_EPSILON = 1.19e-7): its normal would be rounding noise.
inline constexpr double kDegenerateSine = 1.2e-7;

// A closed component is inward-facing when its signed volume is below
// -kVolumeTolerance * (bounding-box diagonal)^3; flatter components have no reliable sign.
inline constexpr double kVolumeTolerance = 1e-9;

// Checks a soup. Never throws for bad data. Topological statistics (edges, components, volume)
// are computed over the kept faces: in range and not degenerate. O(F log F) for F face corners.
ValidationReport validate(const PolygonSoup& soup);
// The same checks on a built mesh (a generated or subdivided one).
ValidationReport validate(const Mesh& mesh);

// The pipeline mesh from a soup: drops degenerate faces, drops vertices no kept face uses
// (renumbering the others, keeping file order), and splits each polygon into n-2 triangles
// along the fan that maximises the smallest triangle's area (so that a quad with three nearly
// collinear corners is split along the diagonal that avoids a sliver). Non-manifold and
// inconsistently oriented faces are kept as they are. normals/tangents/bitangents stay empty.
// Precondition: validate(soup) has no fatal issue (throws InternalError otherwise).
// index_map (when given) receives, per soup vertex, its index in the mesh or -1 if dropped.
Mesh build_mesh(const PolygonSoup& soup, std::vector<std::int64_t>* index_map = nullptr);

}  // namespace prt

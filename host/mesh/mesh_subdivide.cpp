#include "host/mesh/mesh_subdivide.h"

#include "host/core/error.h"
#include "host/mesh/mesh_io.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Subdivider/Uniform/LoopT.hh>
#include <OpenMesh/Tools/Subdivider/Uniform/ModifiedButterFlyT.hh>

#include <algorithm>
#include <mutex>
#include <optional>

namespace prt {
namespace {

using TriMesh = OpenMesh::TriMesh_ArrayKernelT<>;

// The input as an OpenMesh halfedge mesh; faces it rejects are detached (see the header).
std::size_t build_trimesh(const Mesh& in, TriMesh& m) {
  const std::size_t n = in.positions.size();
  for (const auto& t : in.triangles) PRT_CHECK(t[0] < n && t[1] < n && t[2] < n);
  m.reserve(static_cast<unsigned>(n), static_cast<unsigned>(3 * in.triangles.size() / 2),
            static_cast<unsigned>(in.triangles.size()));
  for (const Eigen::Vector3f& p : in.positions) m.add_vertex(TriMesh::Point(p.x(), p.y(), p.z()));
  auto vh = [](std::uint32_t v) { return OpenMesh::VertexHandle(static_cast<int>(v)); };
  std::vector<std::size_t> rejected;
  {
    // add_face reports each rejection on omerr ("complex edge"); the count is our report.
    std::lock_guard<std::mutex> lock(detail::openmesh_mutex());
    detail::OpenMeshLogCapture quiet;
    for (std::size_t f = 0; f < in.triangles.size(); ++f) {
      const auto& t = in.triangles[f];
      if (!m.add_face(vh(t[0]), vh(t[1]), vh(t[2])).is_valid()) rejected.push_back(f);
    }
  }
  for (std::size_t f : rejected) {
    OpenMesh::VertexHandle corners[3];
    for (int k = 0; k < 3; ++k) {
      const OpenMesh::VertexHandle original = vh(in.triangles[f][k]);
      // A vertex no attached face uses can serve the detached face itself (and is then not
      // left behind unused); any other gets a copy. The point is copied first: add_vertex
      // grows the point array that m.point() refers into.
      const TriMesh::Point p = m.point(original);
      corners[k] = m.is_isolated(original) && original != corners[0] && original != corners[1]
                       ? original
                       : m.add_vertex(p);
    }
    PRT_CHECK(m.add_face(corners[0], corners[1], corners[2]).is_valid());
  }
  return rejected.size();
}

// Vertex count after `steps` steps (V' = V + E, E' = 2E + 3F, F' = 4F), or nullopt when it
// would exceed the limit (checked every step, so the counts never overflow).
std::optional<std::size_t> predicted_vertices(std::size_t v, std::size_t e, std::size_t f,
                                              std::size_t steps) {
  for (std::size_t s = 0; s < steps; ++s) {
    v += e;
    e = 2 * e + 3 * f;
    f = 4 * f;
    if (v > kMaxSubdividedVertices) return std::nullopt;
  }
  return v;
}

[[noreturn]] void throw_too_large(std::size_t steps) {
  throw InputError("subdivision", std::to_string(steps) + " steps would make more than " +
                                      std::to_string(kMaxSubdividedVertices) + " vertices");
}

Mesh run(const Mesh& in, TriMesh& m, std::size_t detached, std::size_t steps,
         SubdivisionScheme scheme, SubdivisionStats* stats) {
  if (steps > 0) {
    unsigned max_valence = 0;
    std::size_t thin_interior = 0;
    for (auto v : m.vertices()) {
      max_valence = std::max(max_valence, m.valence(v));
      if (!m.is_boundary(v) && m.valence(v) < 3) ++thin_interior;
    }
    if (scheme == SubdivisionScheme::Loop) {
      OpenMesh::Subdivider::Uniform::LoopT<TriMesh> loop;
      // LoopT precomputes its vertex weights for valences below 50 only.
      constexpr unsigned kLoopPrecomputedValences = 50;
      if (max_valence >= kLoopPrecomputedValences) loop.init_weights(max_valence + 1);
      loop.attach(m);
      PRT_CHECK(loop(steps));
      loop.detach();
    } else {
      if (thin_interior > 0)
        throw InputError("subdivision",
                         "the butterfly scheme needs every interior vertex to have at least 3 "
                         "neighbours, and " +
                             std::to_string(thin_interior) +
                             (thin_interior == 1 ? " vertex has" : " vertices have") + " fewer");
      OpenMesh::Subdivider::Uniform::ModifiedButterflyT<TriMesh> butterfly;
      butterfly.attach(m);
      PRT_CHECK(butterfly(steps));
      butterfly.detach();
    }
  }

  Mesh out;
  out.positions.reserve(m.n_vertices());
  for (auto v : m.vertices()) {
    const TriMesh::Point& p = m.point(v);
    out.positions.emplace_back(p[0], p[1], p[2]);
  }
  out.triangles.reserve(m.n_faces());
  for (auto f : m.faces()) {
    // The next-halfedge cycle keeps the order the face was created with (counter-clockwise).
    auto h = m.halfedge_handle(f);
    std::array<std::uint32_t, 3> t{};
    for (auto& v : t) {
      v = static_cast<std::uint32_t>(m.to_vertex_handle(h).idx());
      h = m.next_halfedge_handle(h);
    }
    out.triangles.push_back(t);
  }
  // Loop leaves vertices without faces at an unspecified position; they do not move.
  for (std::size_t v = 0; v < in.positions.size(); ++v)
    if (m.is_isolated(OpenMesh::VertexHandle(static_cast<int>(v))))
      out.positions[v] = in.positions[v];

  if (stats) {
    stats->steps = steps;
    stats->vertices_before = in.positions.size();
    stats->triangles_before = in.triangles.size();
    stats->vertices_after = out.positions.size();
    stats->triangles_after = out.triangles.size();
    stats->detached_faces = detached;
  }
  return out;
}

}  // namespace

SubdivisionScheme parse_subdivision_scheme(const std::string& name) {
  if (name == "loop") return SubdivisionScheme::Loop;
  if (name == "butterfly") return SubdivisionScheme::Butterfly;
  throw InputError("subdivision scheme",
                   "unknown scheme '" + name + "' (expected 'loop' or 'butterfly')");
}

const char* to_string(SubdivisionScheme scheme) {
  return scheme == SubdivisionScheme::Loop ? "loop" : "butterfly";
}

// The new vertices would have no albedo: refused rather than baked grey.
void refuse_albedo(const Mesh& mesh) {
  if (mesh.has_albedo())
    throw InputError::value("subdivide_to",
                            "the mesh has a per-vertex albedo (vertex colours or a texture), "
                            "which subdivision does not carry to the new vertices: subdivide "
                            "the asset before colouring it, or bake without the albedo "
                            "(--albedo-from none)");
}

Mesh subdivide(const Mesh& mesh, std::size_t steps, SubdivisionScheme scheme,
               SubdivisionStats* stats) {
  refuse_albedo(mesh);
  TriMesh m;
  const std::size_t detached = build_trimesh(mesh, m);
  if (!predicted_vertices(m.n_vertices(), m.n_edges(), m.n_faces(), steps)) throw_too_large(steps);
  return run(mesh, m, detached, steps, scheme, stats);
}

Mesh subdivide_to(const Mesh& mesh, std::size_t target_vertices, SubdivisionScheme scheme,
                  SubdivisionStats* stats) {
  refuse_albedo(mesh);
  TriMesh m;
  const std::size_t detached = build_trimesh(mesh, m);
  std::size_t steps = 0;
  while (true) {
    const auto v = predicted_vertices(m.n_vertices(), m.n_edges(), m.n_faces(), steps);
    if (!v) throw_too_large(steps);
    if (*v >= target_vertices) break;
    if (m.n_edges() == 0)
      throw InputError("subdivision", "a mesh without triangles cannot be subdivided to " +
                                          std::to_string(target_vertices) + " vertices");
    ++steps;
  }
  return run(mesh, m, detached, steps, scheme, stats);
}

}  // namespace prt

#include "host/mesh/mesh_validate.h"

#include "host/core/error.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

namespace prt {
namespace {

using Vec3d = Eigen::Vector3d;

Vec3d to_double(const Eigen::Vector3f& p) { return p.cast<double>(); }

bool is_finite(const Eigen::Vector3f& p) {
  return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z());
}

// Newell's vector: twice the vector area of a (possibly non-planar) polygon. Exact for
// triangles, and for planar polygons its length is twice the area.
Vec3d newell_vector(const std::vector<Eigen::Vector3f>& positions,
                    const std::vector<std::int64_t>& face) {
  Vec3d n = Vec3d::Zero();
  const Vec3d origin = to_double(positions[static_cast<std::size_t>(face[0])]);
  for (std::size_t i = 1; i + 1 < face.size(); ++i) {
    const Vec3d a = to_double(positions[static_cast<std::size_t>(face[i])]) - origin;
    const Vec3d b = to_double(positions[static_cast<std::size_t>(face[i + 1])]) - origin;
    n += a.cross(b);
  }
  return n;
}

enum class FaceClass { Kept, OutOfRange, Degenerate, NonFinite };

// One classification shared by validate() and build_mesh(), so they always agree on which
// faces are kept.
FaceClass classify(const PolygonSoup& soup, const std::vector<std::int64_t>& face,
                   const std::vector<char>& finite) {
  const auto n_vertices = static_cast<std::int64_t>(soup.positions.size());
  for (std::int64_t v : face)
    if (v < 0 || v >= n_vertices) return FaceClass::OutOfRange;
  if (face.size() < 3) return FaceClass::Degenerate;
  std::vector<std::int64_t> sorted = face;
  std::sort(sorted.begin(), sorted.end());
  if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end())
    return FaceClass::Degenerate;
  for (std::int64_t v : face)
    if (!finite[static_cast<std::size_t>(v)]) return FaceClass::NonFinite;
  double longest2 = 0.0;
  for (std::size_t i = 0; i < face.size(); ++i) {
    const auto a = static_cast<std::size_t>(face[i]);
    const auto b = static_cast<std::size_t>(face[(i + 1) % face.size()]);
    longest2 = std::max(
        longest2, (to_double(soup.positions[a]) - to_double(soup.positions[b])).squaredNorm());
  }
  const double twice_area = newell_vector(soup.positions, face).norm();
  if (!(twice_area > kDegenerateSine * longest2)) return FaceClass::Degenerate;
  return FaceClass::Kept;
}

struct UnionFind {
  std::vector<std::uint32_t> parent;
  explicit UnionFind(std::size_t n) : parent(n) {
    std::iota(parent.begin(), parent.end(), std::uint32_t{0});
  }
  std::uint32_t find(std::uint32_t x) {
    while (parent[x] != x) {
      parent[x] = parent[parent[x]];  // path halving keeps trees shallow without recursion
      x = parent[x];
    }
    return x;
  }
  void unite(std::uint32_t a, std::uint32_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

struct DirectedEdge {
  std::uint64_t key;  // (min << 32) | max: the undirected edge
  bool forward;       // traversed from min to max
};

std::string plural(std::size_t n, const char* one, const char* many) {
  return std::to_string(n) + " " + (n == 1 ? one : many);
}

// Splits a kept polygon into triangles along the best fan (see build_mesh's contract).
void triangulate(const std::vector<Eigen::Vector3f>& positions,
                 const std::vector<std::int64_t>& face,
                 std::vector<std::array<std::int64_t, 3>>& out) {
  const std::size_t n = face.size();
  // Beyond this size the O(n^2) search is not worth it; such polygons are rare in meshes
  // meant for baking and a plain fan is still a valid triangulation of a convex polygon.
  constexpr std::size_t kMaxSearchedPolygon = 32;
  std::size_t best_start = 0;
  if (n > 3 && n <= kMaxSearchedPolygon) {
    const Vec3d normal = newell_vector(positions, face);
    double best_score = -std::numeric_limits<double>::infinity();
    for (std::size_t s = 0; s < n; ++s) {
      const Vec3d o = to_double(positions[static_cast<std::size_t>(face[s])]);
      double score = std::numeric_limits<double>::infinity();
      for (std::size_t i = 1; i + 1 < n; ++i) {
        const Vec3d a = to_double(positions[static_cast<std::size_t>(face[(s + i) % n])]) - o;
        const Vec3d b = to_double(positions[static_cast<std::size_t>(face[(s + i + 1) % n])]) - o;
        score = std::min(score, a.cross(b).dot(normal));  // signed: a fold-over scores < 0
      }
      if (score > best_score) {
        best_score = score;
        best_start = s;
      }
    }
  }
  for (std::size_t i = 1; i + 1 < n; ++i)
    out.push_back({face[best_start], face[(best_start + i) % n], face[(best_start + i + 1) % n]});
}

}  // namespace

bool ValidationReport::has_fatal() const {
  return std::any_of(issues.begin(), issues.end(),
                     [](const ValidationIssue& i) { return i.severity == Severity::Fatal; });
}

bool ValidationReport::has_warnings() const {
  return std::any_of(issues.begin(), issues.end(),
                     [](const ValidationIssue& i) { return i.severity == Severity::Warning; });
}

const ValidationIssue* ValidationReport::find(std::string_view code) const {
  for (const ValidationIssue& issue : issues)
    if (issue.code == code) return &issue;
  return nullptr;
}

std::string ValidationReport::fatal_message() const {
  std::string out;
  for (const ValidationIssue& issue : issues) {
    if (issue.severity != Severity::Fatal) continue;
    if (!out.empty()) out += "; ";
    out += issue.message;
  }
  return out;
}

std::string ValidationReport::summary() const {
  std::ostringstream s;
  s << vertices << " vertices, " << faces << " faces in the file";
  if (!has_fatal()) {
    s << "; " << plural(triangles, "triangle", "triangles") << " kept ("
      << plural(polygons, "polygon", "polygons") << " triangulated), "
      << plural(edges, "edge", "edges") << ", " << plural(components, "component", "components")
      << ", " << (closed ? "closed" : "open");
    if (closed_components > 0) s << ", signed volume " << signed_volume;
  }
  s << "\n";
  for (const ValidationIssue& issue : issues)
    s << (issue.severity == Severity::Fatal ? "  error: " : "  warning: ") << issue.message << " ["
      << issue.code << "]\n";
  return s.str();
}

void ValidationReport::add(std::string code, Severity severity, std::size_t count,
                           std::string message) {
  ValidationIssue issue{std::move(code), severity, count, std::move(message)};
  // Fatal issues first so that fatal_message() and summaries lead with what stopped loading.
  if (severity == Severity::Fatal) {
    auto first_warning = std::find_if(issues.begin(), issues.end(), [](const ValidationIssue& i) {
      return i.severity == Severity::Warning;
    });
    issues.insert(first_warning, std::move(issue));
  } else {
    issues.push_back(std::move(issue));
  }
}

namespace {

// The soup's checks, in order, each adding its findings to the report.
class Validator {
 public:
  explicit Validator(const PolygonSoup& soup) : soup_(soup), components_(0) {
    r_.vertices = soup.positions.size();
    r_.faces = soup.faces.size();
  }
  ValidationReport run() {
    if (!check_size()) return r_;
    mark_finite();
    classify_faces();
    vertex_use();
    count_coincident();
    classify_edges();
    count_non_manifold_vertices();
    report_topology();
    if (r_.non_finite_vertices == 0) component_volumes();
    return r_;
  }

 private:
  bool check_size();
  void mark_finite();
  void classify_faces();
  void vertex_use();
  void count_coincident();
  void classify_edges();
  void count_non_manifold_vertices();
  void report_topology();
  void component_volumes();

  const PolygonSoup& soup_;
  ValidationReport r_;
  std::vector<char> finite_;
  // Kept faces (and faces whose only fault is a non-finite vertex, which is already fatal):
  // the ones that take part in the topology.
  std::vector<std::size_t> topo_faces_;
  std::vector<char> used_;
  UnionFind components_;
  // Per component (indexed by union-find root): an edge not shared by exactly two faces, an
  // edge whose two faces disagree in orientation.
  std::vector<char> component_open_, component_inconsistent_;
};

// Empty meshes and meshes beyond 32-bit indices are fatal before anything else.
bool Validator::check_size() {
  ValidationReport& r = r_;
  if (r.vertices == 0 || r.faces == 0) {
    r.add("empty", Severity::Fatal, 0,
          r.vertices == 0
              ? std::string("the mesh has no vertices")
              : "the mesh has " + plural(r.vertices, "vertex", "vertices") + " but no faces");
    return false;
  }
  if (r.vertices > std::numeric_limits<std::uint32_t>::max()) {
    r.add("too-large", Severity::Fatal, r.vertices,
          "the mesh has " + std::to_string(r.vertices) +
              " vertices, more than 32-bit indices can address");
    return false;
  }
  return true;
}

void Validator::mark_finite() {
  ValidationReport& r = r_;
  finite_.assign(r.vertices, 0);
  for (std::size_t v = 0; v < r.vertices; ++v) {
    finite_[v] = is_finite(soup_.positions[v]) ? 1 : 0;
    if (!finite_[v]) ++r.non_finite_vertices;
  }
  if (r.non_finite_vertices > 0) {
    std::size_t first = 0;
    while (finite_[first]) ++first;
    r.add("non-finite-coordinate", Severity::Fatal, r.non_finite_vertices,
          plural(r.non_finite_vertices, "vertex has", "vertices have") +
              " a NaN or infinite coordinate (first: vertex " + std::to_string(first) + ")");
  }
}

void Validator::classify_faces() {
  ValidationReport& r = r_;
  topo_faces_.reserve(r.faces);
  std::size_t first_out_of_range = 0;
  std::int64_t bad_index = 0;
  for (std::size_t f = 0; f < r.faces; ++f) {
    const auto& face = soup_.faces[f];
    switch (classify(soup_, face, finite_)) {
      case FaceClass::OutOfRange:
        if (r.out_of_range_faces++ == 0) {
          first_out_of_range = f;
          for (std::int64_t v : face)
            if (v < 0 || v >= static_cast<std::int64_t>(r.vertices)) {
              bad_index = v;
              break;
            }
        }
        break;
      case FaceClass::Degenerate: ++r.degenerate_faces; break;
      case FaceClass::NonFinite: topo_faces_.push_back(f); break;
      case FaceClass::Kept:
        topo_faces_.push_back(f);
        if (face.size() > 3) ++r.polygons;
        r.triangles += face.size() - 2;
        break;
    }
  }
  if (r.out_of_range_faces > 0)
    r.add("index-out-of-range", Severity::Fatal, r.out_of_range_faces,
          plural(r.out_of_range_faces, "face refers", "faces refer") +
              " to a vertex that does not exist (first: face " +
              std::to_string(first_out_of_range) + ", 0-based vertex index " +
              std::to_string(bad_index) + ", but there are " +
              plural(r.vertices, "vertex", "vertices") + ")");
  if (topo_faces_.empty() && r.out_of_range_faces == 0) {
    r.add("no-valid-face", Severity::Fatal, r.faces,
          (r.faces == 1 ? std::string("the only face is")
                        : "all " + std::to_string(r.faces) + " faces are") +
              " degenerate (fewer than 3 distinct vertices or zero area)");
  }
  if (r.degenerate_faces > 0)
    r.add("degenerate-face", Severity::Warning, r.degenerate_faces,
          plural(r.degenerate_faces, "degenerate face", "degenerate faces") +
              " (fewer than 3 distinct vertices or zero area) dropped");
}

// Vertex use and components.
void Validator::vertex_use() {
  ValidationReport& r = r_;
  used_.assign(r.vertices, 0);
  components_ = UnionFind(r.vertices);
  for (std::size_t f : topo_faces_) {
    const auto& face = soup_.faces[f];
    for (std::size_t i = 0; i < face.size(); ++i) {
      used_[static_cast<std::size_t>(face[i])] = 1;
      components_.unite(static_cast<std::uint32_t>(face[0]), static_cast<std::uint32_t>(face[i]));
    }
  }
  r.unreferenced_vertices = static_cast<std::size_t>(std::count(used_.begin(), used_.end(), 0));
  if (r.unreferenced_vertices > 0 && !topo_faces_.empty())
    r.add("unreferenced-vertex", Severity::Warning, r.unreferenced_vertices,
          plural(r.unreferenced_vertices, "vertex is", "vertices are") +
              " used by no valid face (dropped)");
}

// Exact duplicates among the used vertices: an unwelded seam.
void Validator::count_coincident() {
  ValidationReport& r = r_;
  std::vector<std::uint32_t> order;
  for (std::size_t v = 0; v < r.vertices; ++v)
    if (used_[v] && finite_[v]) order.push_back(static_cast<std::uint32_t>(v));
  auto less = [&](std::uint32_t a, std::uint32_t b) {
    const auto& p = soup_.positions[a];
    const auto& q = soup_.positions[b];
    return std::lexicographical_compare(p.data(), p.data() + 3, q.data(), q.data() + 3);
  };
  std::sort(order.begin(), order.end(), less);
  for (std::size_t i = 1; i < order.size(); ++i)
    if (soup_.positions[order[i]] == soup_.positions[order[i - 1]]) ++r.coincident_vertices;
  if (r.coincident_vertices > 0)
    r.add("coincident-vertices", Severity::Warning, r.coincident_vertices,
          plural(r.coincident_vertices, "vertex has", "vertices have") +
              " the same position as another vertex (an unwelded seam; rays can leak "
              "through it)");
}

// Edges: the directed edges of all topology faces sorted by undirected key, then counted:
// boundary (one use), non-manifold (more than two), inconsistent (two in the same direction).
void Validator::classify_edges() {
  ValidationReport& r = r_;
  // Reserved whole: grown by doubling it would hold up to three times its size at once (at
  // 1.66 million vertices 380 MiB against 150, the peak of the whole load).
  std::size_t corners = 0;
  for (std::size_t f : topo_faces_) corners += soup_.faces[f].size();
  std::vector<DirectedEdge> directed;
  directed.reserve(corners);
  for (std::size_t f : topo_faces_) {
    const auto& face = soup_.faces[f];
    for (std::size_t i = 0; i < face.size(); ++i) {
      const auto a = static_cast<std::uint64_t>(face[i]);
      const auto b = static_cast<std::uint64_t>(face[(i + 1) % face.size()]);
      directed.push_back({(std::min(a, b) << 32) | std::max(a, b), a < b});
    }
  }
  std::sort(directed.begin(), directed.end(),
            [](const DirectedEdge& x, const DirectedEdge& y) { return x.key < y.key; });
  component_open_.assign(r.vertices, 0);
  component_inconsistent_.assign(r.vertices, 0);
  for (std::size_t i = 0; i < directed.size();) {
    std::size_t j = i;
    std::size_t forward = 0;
    while (j < directed.size() && directed[j].key == directed[i].key) {
      forward += directed[j].forward ? 1 : 0;
      ++j;
    }
    const std::size_t uses = j - i;
    const std::uint32_t root = components_.find(static_cast<std::uint32_t>(directed[i].key >> 32));
    ++r.edges;
    if (uses == 1) {
      ++r.boundary_edges;
      component_open_[root] = 1;
    } else if (uses > 2) {
      ++r.non_manifold_edges;
      component_open_[root] = 1;
    } else if (forward != 1) {
      ++r.inconsistent_edges;
      component_inconsistent_[root] = 1;
    }
    i = j;
  }
}

// Non-manifold vertices: the link of a manifold vertex (the opposite edges of its faces) is one
// path or one cycle; a bowtie's link falls apart into several pieces.
void Validator::count_non_manifold_vertices() {
  ValidationReport& r = r_;
  std::vector<std::uint32_t> offsets(r.vertices + 1, 0);
  for (std::size_t f : topo_faces_)
    for (std::int64_t v : soup_.faces[f]) ++offsets[static_cast<std::size_t>(v) + 1];
  std::partial_sum(offsets.begin(), offsets.end(), offsets.begin());
  // For each (vertex, incident face) the neighbours before and after it in that face.
  std::vector<std::array<std::uint32_t, 2>> link(offsets.back());
  std::vector<std::uint32_t> fill(offsets.begin(), offsets.end() - 1);
  for (std::size_t f : topo_faces_) {
    const auto& face = soup_.faces[f];
    const std::size_t n = face.size();
    for (std::size_t i = 0; i < n; ++i) {
      const auto v = static_cast<std::size_t>(face[i]);
      link[fill[v]++] = {static_cast<std::uint32_t>(face[(i + n - 1) % n]),
                         static_cast<std::uint32_t>(face[(i + 1) % n])};
    }
  }
  std::vector<std::uint32_t> local;
  for (std::size_t v = 0; v < r.vertices; ++v) {
    const std::uint32_t begin = offsets[v], end = offsets[v + 1];
    if (end - begin < 2) continue;
    local.clear();
    for (std::uint32_t k = begin; k < end; ++k) {
      local.push_back(link[k][0]);
      local.push_back(link[k][1]);
    }
    std::sort(local.begin(), local.end());
    local.erase(std::unique(local.begin(), local.end()), local.end());
    UnionFind pieces(local.size());
    auto index_of = [&](std::uint32_t w) {
      return static_cast<std::uint32_t>(std::lower_bound(local.begin(), local.end(), w) -
                                        local.begin());
    };
    for (std::uint32_t k = begin; k < end; ++k)
      pieces.unite(index_of(link[k][0]), index_of(link[k][1]));
    std::size_t roots = 0;
    for (std::uint32_t k = 0; k < local.size(); ++k) roots += pieces.find(k) == k ? 1 : 0;
    if (roots > 1) ++r.non_manifold_vertices;
  }
}

void Validator::report_topology() {
  ValidationReport& r = r_;
  if (r.non_manifold_edges > 0)
    r.add("non-manifold-edge", Severity::Warning, r.non_manifold_edges,
          plural(r.non_manifold_edges, "edge is", "edges are") + " shared by more than two faces");
  if (r.non_manifold_vertices > 0)
    r.add("non-manifold-vertex", Severity::Warning, r.non_manifold_vertices,
          plural(r.non_manifold_vertices, "vertex joins", "vertices join") +
              " several separate fans of faces");
  if (r.inconsistent_edges > 0)
    r.add("inconsistent-orientation", Severity::Warning, r.inconsistent_edges,
          plural(r.inconsistent_edges, "edge has", "edges have") +
              " two neighbouring faces with opposite orientations");
  if (r.boundary_edges > 0)
    r.add("boundary-edge", Severity::Warning, r.boundary_edges,
          "the mesh is open: " + plural(r.boundary_edges, "edge is", "edges are") +
              " used by only one face");
  r.closed = !topo_faces_.empty() && r.boundary_edges == 0 && r.non_manifold_edges == 0;
}

// Components, and the signed volume of each closed, consistently oriented one (divergence
// theorem over a fan of each polygon, relative to the component's first vertex to keep the
// determinants small when the mesh is far from the origin). Needs finite positions.
void Validator::component_volumes() {
  ValidationReport& r = r_;
  struct ComponentStats {
    bool present = false;
    Vec3d origin, lo, hi;
    double volume = 0.0;
  };
  std::vector<ComponentStats> stats(r.vertices);
  for (std::size_t v = 0; v < r.vertices; ++v) {
    if (!used_[v]) continue;
    ComponentStats& c = stats[components_.find(static_cast<std::uint32_t>(v))];
    const Vec3d p = to_double(soup_.positions[v]);
    if (!c.present) {
      c.present = true;
      c.origin = c.lo = c.hi = p;
      ++r.components;
    }
    c.lo = c.lo.cwiseMin(p);
    c.hi = c.hi.cwiseMax(p);
  }
  for (std::size_t f : topo_faces_) {
    const auto& face = soup_.faces[f];
    ComponentStats& c = stats[components_.find(static_cast<std::uint32_t>(face[0]))];
    const Vec3d a = to_double(soup_.positions[static_cast<std::size_t>(face[0])]) - c.origin;
    for (std::size_t i = 1; i + 1 < face.size(); ++i) {
      const Vec3d b = to_double(soup_.positions[static_cast<std::size_t>(face[i])]) - c.origin;
      const Vec3d d = to_double(soup_.positions[static_cast<std::size_t>(face[i + 1])]) - c.origin;
      c.volume += a.dot(b.cross(d)) / 6.0;
    }
  }
  for (std::size_t root = 0; root < r.vertices; ++root) {
    const ComponentStats& c = stats[root];
    if (!c.present || component_open_[root]) continue;
    ++r.closed_components;
    if (component_inconsistent_[root]) continue;
    r.signed_volume += c.volume;
    const double diagonal = (c.hi - c.lo).norm();
    if (c.volume < -kVolumeTolerance * diagonal * diagonal * diagonal) ++r.inward_components;
  }
  if (r.inward_components > 0)
    r.add("inward-facing", Severity::Warning, r.inward_components,
          plural(r.inward_components, "closed component faces", "closed components face") +
              " inward (negative signed volume: its faces are clockwise seen from outside)");
}

}  // namespace

ValidationReport validate(const PolygonSoup& soup) { return Validator(soup).run(); }

ValidationReport validate(const Mesh& mesh) {
  PolygonSoup soup;
  soup.positions = mesh.positions;
  soup.faces.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) soup.faces.push_back({t[0], t[1], t[2]});
  return validate(soup);
}

Mesh build_mesh(const PolygonSoup& soup, std::vector<std::int64_t>* index_map) {
  std::vector<char> finite(soup.positions.size());
  for (std::size_t v = 0; v < soup.positions.size(); ++v)
    finite[v] = is_finite(soup.positions[v]) ? 1 : 0;
  std::vector<std::array<std::int64_t, 3>> triangles;
  triangles.reserve(soup.faces.size());
  for (const auto& face : soup.faces) {
    const FaceClass c = classify(soup, face, finite);
    PRT_CHECK(c != FaceClass::OutOfRange && c != FaceClass::NonFinite);
    if (c == FaceClass::Kept) triangulate(soup.positions, face, triangles);
  }
  PRT_CHECK(!triangles.empty());
  PRT_CHECK(soup.positions.size() <= std::numeric_limits<std::uint32_t>::max());

  constexpr std::uint32_t kUnused = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> remap(soup.positions.size(), kUnused);
  for (const auto& t : triangles)
    for (std::int64_t v : t) remap[static_cast<std::size_t>(v)] = 0;
  Mesh mesh;
  for (std::size_t v = 0; v < soup.positions.size(); ++v) {
    if (remap[v] == kUnused) continue;
    remap[v] = static_cast<std::uint32_t>(mesh.positions.size());
    mesh.positions.push_back(soup.positions[v]);
  }
  mesh.triangles.reserve(triangles.size());
  for (const auto& t : triangles)
    mesh.triangles.push_back({remap[static_cast<std::size_t>(t[0])],
                              remap[static_cast<std::size_t>(t[1])],
                              remap[static_cast<std::size_t>(t[2])]});
  if (index_map) {
    index_map->resize(remap.size());
    for (std::size_t v = 0; v < remap.size(); ++v)
      (*index_map)[v] = remap[v] == kUnused ? -1 : std::int64_t{remap[v]};
  }
  return mesh;
}

}  // namespace prt

#include "host/mesh/mesh_gen.h"

#include "host/core/error.h"

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <map>
#include <numbers>
#include <unordered_map>

namespace prt {
namespace {

using Triangle = std::array<std::uint32_t, 3>;

std::uint32_t index_of(std::size_t i) { return static_cast<std::uint32_t>(i); }

// Adds the quad (a, b, c, d), counter-clockwise as seen from the side it should face, as two
// triangles.
void add_quad(Mesh& m, std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d) {
  m.triangles.push_back({a, b, c});
  m.triangles.push_back({a, c, d});
}

// A (segments+1)^2 grid of vertices over a square in a plane of constant z, faced up or down.
void add_grid(Mesh& m, float half_size, float z, int segments, bool facing_up) {
  const auto base = index_of(m.positions.size());
  const int n = segments;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      m.positions.emplace_back(
          half_size * (2.0f * static_cast<float>(i) / static_cast<float>(n) - 1.0f),
          half_size * (2.0f * static_cast<float>(j) / static_cast<float>(n) - 1.0f), z);
  auto at = [&](int i, int j) {
    return base + index_of(static_cast<std::size_t>(j * (n + 1) + i));
  };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      // Increasing i (x) then j (y) is counter-clockwise seen from +z.
      if (facing_up)
        add_quad(m, at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
      else
        add_quad(m, at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j));
    }
}

}  // namespace

Mesh make_sphere(int subdivisions, float radius) {
  // 9 steps is 2.6 million vertices; the next is 10.5 million, beyond any use here.
  constexpr int kMaxSphereSubdivisions = 9;
  if (subdivisions < 0 || subdivisions > kMaxSphereSubdivisions)
    throw InputError("sphere subdivisions", "must be between 0 and " +
                                                std::to_string(kMaxSphereSubdivisions) + ", got " +
                                                std::to_string(subdivisions));
  if (!(radius > 0.0f)) throw InputError("sphere radius", "must be positive");

  // The icosahedron's 12 vertices are the cyclic permutations of (+-1, +-phi, 0).
  const double phi = std::numbers::phi;
  const double base[12][3] = {{-1, phi, 0}, {1, phi, 0}, {-1, -phi, 0}, {1, -phi, 0},
                              {0, -1, phi}, {0, 1, phi}, {0, -1, -phi}, {0, 1, -phi},
                              {phi, 0, -1}, {phi, 0, 1}, {-phi, 0, -1}, {-phi, 0, 1}};
  std::vector<Eigen::Vector3d> unit;
  for (const auto& p : base) unit.push_back(Eigen::Vector3d(p[0], p[1], p[2]).normalized());
  std::vector<Triangle> faces = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                 {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                 {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                 {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  // The solid is convex and centred on the origin: outward means away from the origin.
  for (Triangle& t : faces)
    if ((unit[t[1]] - unit[t[0]]).cross(unit[t[2]] - unit[t[0]]).dot(unit[t[0]]) < 0.0)
      std::swap(t[1], t[2]);

  for (int s = 0; s < subdivisions; ++s) {
    std::unordered_map<std::uint64_t, std::uint32_t> midpoint;
    auto split = [&](std::uint32_t a, std::uint32_t b) {
      const std::uint64_t key = (std::uint64_t{std::min(a, b)} << 32) | std::max(a, b);
      auto [it, inserted] = midpoint.try_emplace(key, index_of(unit.size()));
      if (inserted) unit.push_back((unit[a] + unit[b]).normalized());
      return it->second;
    };
    std::vector<Triangle> finer;
    finer.reserve(4 * faces.size());
    for (const Triangle& t : faces) {
      const std::uint32_t ab = split(t[0], t[1]), bc = split(t[1], t[2]), ca = split(t[2], t[0]);
      finer.push_back({t[0], ab, ca});
      finer.push_back({ab, t[1], bc});
      finer.push_back({ca, bc, t[2]});
      finer.push_back({ab, bc, ca});
    }
    faces = std::move(finer);
  }

  Mesh m;
  m.positions.reserve(unit.size());
  for (const Eigen::Vector3d& u : unit)
    m.positions.push_back((u * static_cast<double>(radius)).cast<float>());
  m.triangles = std::move(faces);
  return m;
}

Mesh make_box(const Eigen::Vector3f& half_extents, int segments) {
  if (segments < 1) throw InputError("box segments", "must be at least 1");
  if (!(half_extents.minCoeff() > 0.0f)) throw InputError("box size", "must be positive");
  const int n = segments;
  Mesh m;
  // Vertices are shared between faces through their integer lattice coordinates in [0, n]^3.
  std::map<std::array<int, 3>, std::uint32_t> lattice;
  auto vertex = [&](const std::array<int, 3>& l) {
    auto [it, inserted] = lattice.try_emplace(l, index_of(m.positions.size()));
    if (inserted) {
      Eigen::Vector3f p;
      for (int k = 0; k < 3; ++k)
        p[k] = half_extents[k] *
               (2.0f * static_cast<float>(l[static_cast<std::size_t>(k)]) / static_cast<float>(n) -
                1.0f);
      m.positions.push_back(p);
    }
    return it->second;
  };
  for (int axis = 0; axis < 3; ++axis) {
    // (u, v, axis) is a cyclic permutation of (x, y, z): e_u x e_v = e_axis.
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    for (int side : {0, n}) {
      auto at = [&](int i, int j) {
        std::array<int, 3> l{};
        l[static_cast<std::size_t>(axis)] = side;
        l[static_cast<std::size_t>(u)] = i;
        l[static_cast<std::size_t>(v)] = j;
        return vertex(l);
      };
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
          if (side == n)
            add_quad(m, at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
          else
            add_quad(m, at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j));
        }
    }
  }
  return m;
}

Mesh make_torus(float major_radius, float minor_radius, int major_segments, int minor_segments) {
  if (!(minor_radius > 0.0f && minor_radius < major_radius))
    throw InputError("torus radii", "need 0 < minor radius < major radius");
  if (major_segments < 3 || minor_segments < 3)
    throw InputError("torus segments", "need at least 3 segments around each circle");
  const int nu = major_segments, nv = minor_segments;
  Mesh m;
  m.positions.reserve(static_cast<std::size_t>(nu * nv));
  for (int i = 0; i < nu; ++i) {
    const double phi = 2.0 * std::numbers::pi * i / nu;
    for (int j = 0; j < nv; ++j) {
      const double theta = 2.0 * std::numbers::pi * j / nv;
      const double ring = major_radius + minor_radius * std::cos(theta);
      m.positions.emplace_back(static_cast<float>(ring * std::cos(phi)),
                               static_cast<float>(ring * std::sin(phi)),
                               static_cast<float>(minor_radius * std::sin(theta)));
    }
  }
  auto at = [&](int i, int j) {
    return index_of(static_cast<std::size_t>((i % nu) * nv + (j % nv)));
  };
  // d/dphi x d/dtheta points out of the tube, so increasing i then j is counter-clockwise
  // seen from outside.
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j)
      add_quad(m, at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
  return m;
}

Mesh make_plane_occluder(const PlaneOccluderParams& p) {
  if (!(p.ground_half_size > 0.0f && p.occluder_half_size > 0.0f && p.occluder_height > 0.0f))
    throw InputError("plane_occluder", "sizes and height must be positive");
  if (p.ground_segments < 1 || p.occluder_segments < 1)
    throw InputError("plane_occluder", "segment counts must be at least 1");
  Mesh m;
  add_grid(m, p.ground_half_size, 0.0f, p.ground_segments, /*facing_up=*/true);
  add_grid(m, p.occluder_half_size, p.occluder_height, p.occluder_segments, /*facing_up=*/false);
  return m;
}

namespace {

// Sum of a corner function over the occluder's corners, with the inclusion-exclusion signs, for
// the viewpoint (x, y) on the ground.
template <class Corner>
double over_corners(const PlaneOccluderParams& p, double x, double y, Corner corner) {
  const double a = p.occluder_half_size;
  return corner(a - x, a - y) - corner(-a - x, a - y) - corner(a - x, -a - y) +
         corner(-a - x, -a - y);
}

}  // namespace

double plane_occluder_solid_angle(const PlaneOccluderParams& p, double x, double y) {
  const double h = p.occluder_height;
  return over_corners(p, x, y, [h](double u, double v) {
    return std::atan(u * v / (h * std::sqrt(h * h + u * u + v * v)));
  });
}

double plane_occluder_projected_solid_angle(const PlaneOccluderParams& p, double x, double y) {
  const double h = p.occluder_height;
  return over_corners(p, x, y, [h](double u, double v) {
    const double X = u / h, Y = v / h;
    const double sx = std::sqrt(1.0 + X * X), sy = std::sqrt(1.0 + Y * Y);
    return 0.5 * (X / sx * std::atan(Y / sx) + Y / sy * std::atan(X / sy));
  });
}

const std::vector<std::string>& mesh_kinds() {
  static const std::vector<std::string> kinds = {"sphere", "box", "plane_occluder", "torus"};
  return kinds;
}

Mesh make_disc(float radius, int rings) {
  if (rings < 1) throw InputError("disc rings", "must be at least 1");
  if (!(radius > 0.0f)) throw InputError("disc radius", "must be positive");
  Mesh m;
  m.positions.push_back({0, 0, 0});
  // first[k]: index of ring k's first vertex; ring k has 6k vertices at angles 2 pi j / 6k.
  std::vector<std::uint32_t> first(static_cast<std::size_t>(rings) + 2, 0);
  for (int k = 1; k <= rings; ++k) {
    first[static_cast<std::size_t>(k)] = static_cast<std::uint32_t>(m.positions.size());
    const double r = double(radius) * k / rings;
    for (int j = 0; j < 6 * k; ++j) {
      const double a = 2 * std::numbers::pi * j / (6.0 * k);
      m.positions.push_back({static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)), 0.0f});
    }
  }
  const auto ring_vertex = [&](int k, int j) {
    if (k == 0) return std::uint32_t{0};
    const int n = 6 * k;
    return first[static_cast<std::size_t>(k)] + static_cast<std::uint32_t>(((j % n) + n) % n);
  };
  // Between ring k - 1 (inner, 6(k-1) vertices; the centre for k = 1) and ring k: advance
  // along whichever ring's next vertex has the smaller angle, counter-clockwise seen from +z.
  for (int k = 1; k <= rings; ++k) {
    const int n_in = std::max(1, 6 * (k - 1)), n_out = 6 * k;
    int i = 0, o = 0;
    while (i < (k == 1 ? 0 : n_in) || o < n_out) {
      const double next_in = k == 1 ? 2.0 : double(i + 1) / n_in;
      const double next_out = double(o + 1) / n_out;
      if (o < n_out && (next_out <= next_in || i >= (k == 1 ? 0 : n_in))) {
        m.triangles.push_back({ring_vertex(k - 1, i), ring_vertex(k, o), ring_vertex(k, o + 1)});
        ++o;
      } else {
        m.triangles.push_back({ring_vertex(k - 1, i), ring_vertex(k, o), ring_vertex(k - 1, i + 1)});
        ++i;
      }
    }
  }
  return m;
}

Mesh on_ground_disc(const Mesh& mesh, char up, float radius_factor, int rings) {
  if (mesh.positions.empty()) throw InputError("ground disc", "the mesh is empty");
  if (up != 'x' && up != 'y' && up != 'z')
    throw InputError("ground disc", std::string("unknown up axis '") + up + "'");
  if (!(radius_factor > 0.0f)) throw InputError("ground disc", "the radius factor must be positive");
  const int a = up - 'x', b = (a + 1) % 3, c = (a + 2) % 3;  // up, then two horizontal axes
  Eigen::Vector3f lo = mesh.positions[0], hi = lo;
  for (const auto& p : mesh.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const float half = 0.5f * std::max(hi[b] - lo[b], hi[c] - lo[c]);
  const float radius = radius_factor * half;
  const Mesh disc = make_disc(radius, rings);
  Mesh out;
  out.positions = mesh.positions;
  out.triangles = mesh.triangles;
  const auto offset = static_cast<std::uint32_t>(out.positions.size());
  for (const auto& p : disc.positions) {
    Eigen::Vector3f q;
    q[a] = lo[a];
    q[b] = 0.5f * (lo[b] + hi[b]) + p.x();
    q[c] = 0.5f * (lo[c] + hi[c]) + p.y();
    out.positions.push_back(q);
  }
  // (b, c, a) is a right-handed frame for every a, so the disc's +z lands on +up.
  for (const auto& t : disc.triangles)
    out.triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
  return out;
}

Mesh make_mesh(const std::string& kind) {
  if (kind == "sphere") return make_sphere(4);
  if (kind == "box") return make_box(Eigen::Vector3f::Ones(), 16);
  if (kind == "plane_occluder") return make_plane_occluder();
  if (kind == "torus") return make_torus();
  std::string list;
  for (const std::string& k : mesh_kinds()) list += (list.empty() ? "" : ", ") + k;
  throw InputError("mesh kind", "unknown kind '" + kind + "' (expected one of: " + list + ")");
}

}  // namespace prt

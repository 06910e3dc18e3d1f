// Tests of host/rays/ray_caster.h on generated meshes (host/mesh/mesh_gen.h) with known answers:
// a convex surface sees everything, a closed box blinds its inside, the plane-occluder scene
// blocks the analytic projected solid angle, closest hits reproduce their hit points, results
// do not depend on scale, batching or threads, and bad input is a clear error.
#include "host/rays/ray_caster.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Geometry>

#include "host/core/error.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"
#include "host/core/sampling.h"

namespace prt {
namespace {

using V = Eigen::Vector3f;
constexpr double kPi = std::numbers::pi;
constexpr float kInfF = std::numeric_limits<float>::infinity();
constexpr RayBatching kBoth[] = {RayBatching::kPackets, RayBatching::kStreams};

const char* name(RayBatching b) { return b == RayBatching::kPackets ? "packets" : "streams"; }

RayCaster make_caster(const Mesh& m, RayBatching b) {
  RayCasterOptions o;
  o.batching = b;
  return RayCaster(m, o);
}

// Per-vertex frames as the bake builds them: (tangent, bitangent, normal) from compute_frames,
// turned about the normal by the vertex's azimuth so that vertices do not share one pattern.
struct VertexData {
  std::vector<V> positions, normals, errors;
  std::vector<Frame> frames;
};
VertexData vertex_data(Mesh m, std::uint64_t azimuth_seed = 5) {
  compute_frames(m);
  VertexData d{m.positions, m.normals, vertex_spawn_errors(m), {}};
  for (std::size_t v = 0; v < m.positions.size(); ++v) {
    Frame f;
    f.col(0) = m.tangents[v];
    f.col(1) = m.bitangents[v];
    f.col(2) = m.normals[v];
    const float a = vertex_azimuth(azimuth_seed, static_cast<std::uint32_t>(v));
    d.frames.push_back(f * Eigen::AngleAxisf(a, V::UnitZ()).toRotationMatrix());
  }
  return d;
}

Mesh scaled(Mesh m, float s) {
  for (V& p : m.positions) p *= s;
  m.clear_frames();
  return m;
}

std::vector<std::uint8_t> visibility(const RayCaster& rc, const VertexData& d,
                                     const std::vector<V>& dirs) {
  std::vector<std::uint8_t> vis(d.positions.size() * dirs.size(), 7);
  rc.vertex_visibility(d.positions, d.normals, d.errors, d.frames, 0, d.positions.size(), dirs,
                       vis.data());
  return vis;
}
std::vector<RayHit> hits(const RayCaster& rc, const VertexData& d, const std::vector<V>& dirs) {
  std::vector<RayHit> h(d.positions.size() * dirs.size());
  rc.vertex_hits(d.positions, d.normals, d.errors, d.frames, 0, d.positions.size(), dirs, h.data());
  return h;
}

// Directions over the whole sphere: the uniform hemisphere set and its mirror image.
std::vector<V> sphere_dirs(int half) {
  std::vector<V> d = uniform_hemisphere_samples(half, 17);
  const std::size_t n = d.size();
  for (std::size_t i = 0; i < n; ++i) d.push_back(V(d[i].x(), d[i].y(), -d[i].z()));
  return d;
}

V interpolate(const Mesh& m, const RayHit& h) {
  const auto& t = m.triangles[h.prim];
  return (1 - h.u - h.v) * m.positions[t[0]] + h.u * m.positions[t[1]] + h.v * m.positions[t[2]];
}

std::size_t count_different(const std::vector<std::uint8_t>& a,
                            const std::vector<std::uint8_t>& b) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) n += a[i] != b[i];
  return n;
}

// ---- Bad input ----

TEST(RayCaster, EmptyMeshIsInputError) {
  EXPECT_THROW(RayCaster(Mesh{}), InputError);
  Mesh points_only;
  points_only.positions = {V(0, 0, 0), V(1, 0, 0), V(0, 1, 0)};
  try {
    RayCaster rc(points_only);
    FAIL() << "no triangles must be rejected";
  } catch (const InputError& e) {
    EXPECT_EQ(e.subject(), "mesh");
    EXPECT_NE(e.problem().find("empty"), std::string::npos) << e.what();
  }
}

TEST(RayCaster, BadIndexOrNonFinitePositionIsInputError) {
  Mesh m;
  m.positions = {V(0, 0, 0), V(1, 0, 0), V(0, 1, 0)};
  m.triangles = {{0, 1, 3}};
  try {
    RayCaster rc(m);
    FAIL() << "index 3 of 3 vertices must be rejected";
  } catch (const InputError& e) {
    EXPECT_EQ(e.subject(), "mesh");
    EXPECT_NE(e.problem().find("vertex 3"), std::string::npos) << e.what();
  }
  m.triangles = {{0, 1, 2}};
  m.positions[1].x() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(RayCaster{m}, InputError);
  m.positions[1].x() = std::numeric_limits<float>::infinity();
  EXPECT_THROW(RayCaster{m}, InputError);
}

TEST(RayCaster, RejectedEmbreeConfigIsRuntimeError) {
  RayCasterOptions o;
  o.embree_config = "threads=not-a-number";
  try {
    RayCaster rc(make_box(), o);
    FAIL() << "Embree accepted a bad configuration";
  } catch (const InputError&) {
    FAIL() << "an Embree failure is not an input error of the mesh";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("rtcNewDevice"), std::string::npos) << e.what();
  }
}

// The error callback path: Embree's own message must reach what(), both for a failure on the
// calling thread (a buffer allocation) and for one inside the BVH build (rtcCommitScene, whose
// work runs on Embree's worker threads).
TEST(RayCaster, EmbreeErrorsCarryEmbreeMessage) {
  const Mesh m = make_sphere(5);  // 10242 vertices, 20480 triangles
  const std::size_t buffer_bytes = 12 * (m.positions.size() + m.triangles.size()) + 8;
  struct Case {
    std::size_t limit;
    const char* call;
  };
  // 64 bytes: not even the vertex buffer. 1.5x the buffers: they fit, the BVH (measured
  // 2-4 MB for this mesh) does not.
  for (const Case& c : {Case{64, "rtcNewBuffer"}, Case{buffer_bytes * 3 / 2, "rtcCommitScene"}}) {
    RayCasterOptions o;
    o.memory_limit_bytes = c.limit;
    try {
      RayCaster rc(m, o);
      ADD_FAILURE() << "the memory limit " << c.limit << " was not enforced";
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(c.call), std::string::npos) << what;
      EXPECT_NE(what.find("RTC_ERROR_OUT_OF_MEMORY"), std::string::npos) << what;
      // Embree 3.13's text for an allocation refused by the memory monitor.
      EXPECT_NE(what.find("memory monitor"), std::string::npos) << what;
    }
  }
  RayCasterOptions generous;
  generous.memory_limit_bytes = std::size_t{256} << 20;  // changes nothing
  const RayCaster ok(m, generous);
  const V origin(0, 0, 0), dir(0, 0, 1);
  std::uint8_t vis = 7;
  ok.occluded(&origin, &dir, 1, 0.0f, &vis);
  EXPECT_EQ(vis, 0);
}

TEST(RayCaster, PreconditionViolationsAreInternalErrors) {
  const Mesh m = make_box();
  const VertexData d = vertex_data(m);
  const RayCaster rc(m);
  const std::vector<V> dirs = cosine_hemisphere_samples(8, 1);
  std::vector<std::uint8_t> vis(d.positions.size() * dirs.size());
  const std::size_t nv = d.positions.size();
  EXPECT_THROW(
      rc.vertex_visibility(d.positions, d.normals, d.errors, d.frames, 2, 1, dirs, vis.data()),
      InternalError);
  EXPECT_THROW(
      rc.vertex_visibility(d.positions, d.normals, d.errors, d.frames, 0, nv + 1, dirs, vis.data()),
      InternalError);
  std::vector<V> short_normals(d.normals.begin(), d.normals.end() - 1);
  EXPECT_THROW(
      rc.vertex_visibility(d.positions, short_normals, d.errors, d.frames, 0, 1, dirs, vis.data()),
      InternalError);
  EXPECT_THROW(
      rc.vertex_visibility(d.positions, d.normals, short_normals, d.frames, 0, 1, dirs, vis.data()),
      InternalError);
  EXPECT_THROW(
      rc.vertex_visibility(d.positions, d.normals, d.errors, d.frames, 0, 1, dirs, nullptr),
      InternalError);
  EXPECT_THROW(rc.occluded(d.positions.data(), d.normals.data(), 1, -1.0f, vis.data()),
               InternalError);
}

// Empty work is valid and touches nothing (null outputs allowed).
TEST(RayCaster, EmptyRangesWriteNothing) {
  const Mesh m = make_box();
  const VertexData d = vertex_data(m);
  const RayCaster rc(m);
  rc.vertex_visibility(d.positions, d.normals, d.errors, d.frames, 3, 3,
                       cosine_hemisphere_samples(8, 1), nullptr);
  rc.vertex_visibility(d.positions, d.normals, d.errors, d.frames, 0, 5, {}, nullptr);
  rc.vertex_hits(d.positions, d.normals, d.errors, d.frames, 4, 4, cosine_hemisphere_samples(8, 1),
                 nullptr);
  rc.occluded(nullptr, nullptr, 0, 0.0f, nullptr);
  rc.intersect(nullptr, nullptr, 0, 0.0f, nullptr);
}

// ---- Ray origins ----

// spawn_origin moves p by exactly the documented bound along n_g, to the side dir leaves
// towards, and its rounding never brings the origin back towards the surface: in exact
// arithmetic (double holds every float sum and product here), the displacement along n_g is at
// least dot(|n_g|, p_error) and on each axis at least the offset's component.
TEST(RayCaster, SpawnOriginIsOffsetByTheErrorBoundAwayFromTheSurface) {
  const V p(0.3f, -1.7f, 2.5f), err(1e-6f, 2e-6f, 3e-6f);
  const V n = V(1, -2, 0.5f).normalized();
  const double bound = n.cast<double>().cwiseAbs().dot(err.cast<double>());
  for (const V& dir : {V(0.2f, -0.9f, 0.1f), V(-0.2f, 0.9f, -0.1f), V(0.9f, 0.5f, 0.2f)}) {
    const float side = n.dot(dir) < 0 ? -1.0f : 1.0f;
    const V o = spawn_origin(p, n, err, dir);
    const Eigen::Vector3d moved = o.cast<double>() - p.cast<double>();
    EXPECT_GE(side * moved.dot(n.cast<double>()), bound * (1 - 1e-6)) << dir.transpose();
    for (int i = 0; i < 3; ++i) {
      const double want = side * bound * n[i];
      EXPECT_GE(moved[i] * (want > 0 ? 1 : -1), std::abs(want)) << "axis " << i;
      // ... and not much more: the offset plus two floats of rounding (p + offset, nextafter).
      const double ulp = std::nextafter(std::abs(o[i]), kInfF) - std::abs(o[i]);
      EXPECT_LE(std::abs(moved[i]), std::abs(want) + 2 * ulp) << "axis " << i;
    }
  }
  // No error, no offset; a zero normal component moves nothing on that axis.
  EXPECT_EQ(spawn_origin(p, n, V::Zero(), n), p);
  const V o = spawn_origin(p, V::UnitZ(), err, V::UnitZ());
  EXPECT_EQ(o.x(), p.x());
  EXPECT_EQ(o.y(), p.y());
  EXPECT_GT(o.z(), p.z() + err.z() * 0.999f);
}

// The error bounds are gamma(kSpawnErrorUlps) times the largest |coordinate| over the triangles
// at the point, on every axis: at a vertex its one-ring (so a vertex at the coordinate origin
// still gets the scale of its edges), inside a triangle its three vertices. They scale with the
// mesh.
TEST(RayCaster, SpawnErrorsAreTheOneRingFloatBound) {
  EXPECT_FLOAT_EQ(spawn_gamma(1), std::ldexp(1.0f, -24));
  EXPECT_GT(spawn_gamma(kSpawnErrorUlps), kSpawnErrorUlps * std::ldexp(1.0f, -24));
  Mesh m;
  m.positions = {V(0, 0, 0), V(1, 0, 0.5f), V(0, -2, 0), V(4, 4, 4)};
  m.triangles = {{0, 1, 2}};
  const float g = spawn_gamma(kSpawnErrorUlps);
  const std::vector<V> e = vertex_spawn_errors(m);
  ASSERT_EQ(e.size(), 4u);
  for (int v = 0; v < 3; ++v) EXPECT_EQ(e[std::size_t(v)], V::Constant(g * 2)) << v;
  EXPECT_EQ(e[3], V::Constant(g * 4));  // on no triangle: its own coordinates
  EXPECT_EQ(triangle_spawn_error(m, 0), V::Constant(g * 2));
  const RayCaster rc(m);
  EXPECT_EQ(rc.vertex_errors(), e);
  RayCasterOptions without;
  without.vertex_errors = false;
  EXPECT_TRUE(RayCaster(m, without).vertex_errors().empty());
  const std::vector<float> bounds = vertex_spawn_error_bounds(m);
  ASSERT_EQ(bounds.size(), e.size());
  for (std::size_t v = 0; v < e.size(); ++v) EXPECT_EQ(V::Constant(bounds[v]), e[v]) << v;
  for (float s : {1e-3f, 1e3f}) {
    Mesh big = m;
    for (V& p : big.positions) p *= s;
    const std::vector<V> es = vertex_spawn_errors(big);
    for (std::size_t v = 0; v < 4; ++v)
      EXPECT_LT((es[v] - s * e[v]).norm(), 1e-6f * s * e[v].norm()) << s;
  }
  Mesh bad = m;
  bad.triangles.push_back({0, 1, 9});
  EXPECT_THROW(vertex_spawn_errors(bad), InternalError);
}

// ---- Visibility with known answers ----

// A vertex of a convex surface sees the whole hemisphere above its tangent plane: the solid is
// on the other side of that plane. Exact normals (position / radius, host/mesh/mesh_gen.h) make it
// rigorous: the ray stays above the plane, the inscribed mesh is below it.
TEST(RayCaster, SphereVertexSeesEverything) {
  Mesh m = make_sphere(3, 2.0f);
  VertexData d;
  d.errors = vertex_spawn_errors(m);
  for (const V& p : m.positions) {
    const V n = p.normalized();
    Frame f;
    f.col(0) = tangent_for_normal(n);
    f.col(1) = n.cross(f.col(0));
    f.col(2) = n;
    d.positions.push_back(p);
    d.normals.push_back(n);
    d.frames.push_back(f);
  }
  const std::vector<V> dirs = cosine_hemisphere_samples(256, 2);
  for (RayBatching b : kBoth) {
    const RayCaster rc = make_caster(m, b);
    const auto vis = visibility(rc, d, dirs);
    EXPECT_EQ(std::count(vis.begin(), vis.end(), 1), static_cast<long>(vis.size())) << name(b);
    const auto h = hits(rc, d, dirs);
    EXPECT_TRUE(std::all_of(h.begin(), h.end(), [](const RayHit& x) {
      return x.prim == RayHit::kNoHit;
    })) << name(b);
  }
}

// Every ray from inside a closed box is blocked: back faces count, and rays aimed exactly at
// edges and corners (shared by several triangles) must not leak through (robust mode).
TEST(RayCaster, PointInsideClosedBoxSeesNothing) {
  const Mesh m = make_box(Eigen::Vector3f::Ones(), 4);
  std::vector<V> dirs = sphere_dirs(2048);
  for (int x = -1; x <= 1; ++x)
    for (int y = -1; y <= 1; ++y)
      for (int z = -1; z <= 1; ++z)
        if (x || y || z) dirs.push_back(V(float(x), float(y), float(z)).normalized());
  // Through the grid lines of the faces (segments = 4: lines at 0 and +-0.5).
  dirs.push_back(V(0.5f, 0.5f, 1).normalized());
  dirs.push_back(V(1, -0.5f, 0).normalized());
  for (const V& origin : {V(0, 0, 0), V(0.5f, -0.25f, 0.9f), V(-0.99f, 0.99f, -0.99f)}) {
    const std::vector<V> origins(dirs.size(), origin);
    for (RayBatching b : kBoth) {
      const RayCaster rc = make_caster(m, b);
      std::vector<std::uint8_t> vis(dirs.size(), 7);
      rc.occluded(origins.data(), dirs.data(), dirs.size(), 0.0f, vis.data());
      EXPECT_EQ(std::count(vis.begin(), vis.end(), 0), static_cast<long>(dirs.size()))
          << name(b) << " from " << origin.transpose();
      std::vector<RayHit> h(dirs.size());
      rc.intersect(origins.data(), dirs.data(), dirs.size(), 0.0f, h.data());
      EXPECT_TRUE(std::none_of(h.begin(), h.end(),
                               [](const RayHit& x) { return x.prim == RayHit::kNoHit; }));
    }
  }
}

// Rays aimed exactly at the edges shared by two triangles of a closed, finely tessellated
// sphere, from inside: none may slip between the two (RTC_SCENE_FLAG_ROBUST). Without the
// flag, measured: ~5% of these rays leak on this mesh. (Rays aimed exactly at a vertex shared
// by six triangles can still leak in robust mode, ~1.5% of such rays on a 6-times subdivided
// icosphere; rays in random directions essentially never pass exactly through a vertex.)
TEST(RayCaster, RaysThroughSharedEdgesDoNotLeak) {
  const Mesh m = make_sphere(5, 1.0f);
  for (RayBatching b : kBoth) {
    const RayCaster rc = make_caster(m, b);
    for (const V& origin : {V(0, 0, 0), V(0.1f, 0.2f, -0.05f)}) {
      std::vector<V> dirs;
      for (const auto& t : m.triangles)
        for (int k = 0; k < 3; ++k)
          dirs.push_back(
              (0.5f * (m.positions[t[std::size_t(k)]] + m.positions[t[std::size_t(k + 1) % 3]]) -
               origin)
                  .normalized());
      const std::vector<V> origins(dirs.size(), origin);
      std::vector<std::uint8_t> vis(dirs.size(), 7);
      rc.occluded(origins.data(), dirs.data(), dirs.size(), 0.0f, vis.data());
      EXPECT_EQ(std::count(vis.begin(), vis.end(), 1), 0)
          << name(b) << " from " << origin.transpose();
    }
  }
}

// Plane-occluder scene: the fraction of cosine-weighted rays from a ground vertex that the
// occluder blocks is its projected solid angle / pi (host/mesh/mesh_gen.h's closed form).
// Tolerance from the sample count: 5 binomial standard deviations of plain Monte Carlo,
// 5 sqrt(p (1 - p) / S). The scrambled-net samples do better than that (the integrand is an
// indicator, ~S^-0.75 instead of S^-0.5), and the worst of the 1089 vertices stays well inside
// (printed); a leaking occluder, a missing offset or rays in the wrong frame are off by
// tens of standard deviations.
TEST(RayCaster, PlaneOccluderBlocksProjectedSolidAngle) {
  const PlaneOccluderParams params;  // G = 4, a = 1, h = 1
  const Mesh m = make_plane_occluder(params);
  const VertexData d = vertex_data(m);
  const std::size_t ground = 33 * 33;  // (ground_segments + 1)^2 vertices come first
  const int s = 4096;
  const std::vector<V> dirs = cosine_hemisphere_samples(s, 11);
  for (RayBatching b : kBoth) {
    const RayCaster rc = make_caster(m, b);
    std::vector<std::uint8_t> vis(ground * dirs.size());
    rc.vertex_visibility(d.positions, d.normals, d.errors, d.frames, 0, ground, dirs, vis.data());
    double worst = 0, sum_error = 0;
    bool saw_origin = false;
    for (std::size_t v = 0; v < ground; ++v) {
      const V p = d.positions[v];
      ASSERT_EQ(p.z(), 0.0f);
      const double expected = plane_occluder_projected_solid_angle(params, p.x(), p.y()) / kPi;
      const long blocked = std::count(vis.begin() + long(v * dirs.size()),
                                      vis.begin() + long((v + 1) * dirs.size()), 0);
      const double fraction = double(blocked) / s;
      const double sigma = std::sqrt(std::max(expected * (1 - expected), 1.0 / s) / s);
      EXPECT_NEAR(fraction, expected, 5 * sigma) << name(b) << " vertex at " << p.transpose();
      worst = std::max(worst, std::abs(fraction - expected) / sigma);
      sum_error += fraction - expected;
      if (p.x() == 0 && p.y() == 0) {
        saw_origin = true;
        EXPECT_NEAR(expected, 0.5541, 1e-4);  // 4 corners of P(1, 1) = 0.4352, over pi
      }
    }
    EXPECT_TRUE(saw_origin);
    // No bias: the mean error over vertices (independent azimuths) is far below one sigma.
    EXPECT_LT(std::abs(sum_error / double(ground)), 0.2 / std::sqrt(double(s)));
    std::printf("  %s: worst vertex %.2f binomial sigmas, mean error %.2e\n", name(b), worst,
                sum_error / double(ground));
  }
}

// A vertex on the outer equator of a torus has the whole torus behind its tangent plane; one
// on the inner equator looks across the hole at the far side of the tube and is partly blocked.
TEST(RayCaster, TorusSelfShadowing) {
  const Mesh m = make_torus(1.0f, 0.4f, 64, 32);
  const VertexData d = vertex_data(m);
  const std::vector<V> dirs = cosine_hemisphere_samples(1024, 4);
  const RayCaster rc(m);
  const auto vis = visibility(rc, d, dirs);
  auto blocked = [&](std::size_t v) {
    return std::count(vis.begin() + long(v * dirs.size()),
                      vis.begin() + long((v + 1) * dirs.size()), 0);
  };
  std::size_t outer = 0, inner = 0;
  for (std::size_t v = 0; v < m.positions.size(); ++v) {
    const V p = m.positions[v];
    const float r = std::hypot(p.x(), p.y());
    if (std::abs(p.z()) > 1e-6f) continue;
    if (r > 1.39f) {
      ++outer;
      EXPECT_EQ(blocked(v), 0) << p.transpose();
    } else if (r < 0.61f) {
      ++inner;
      EXPECT_GT(blocked(v), 100) << p.transpose();
      EXPECT_LT(blocked(v), 1000) << p.transpose();
    }
  }
  EXPECT_EQ(outer, 64u);
  EXPECT_EQ(inner, 64u);
}

// vertex_visibility and vertex_hits cast exactly the rays their contract names (origin
// spawn_origin(p, n, error, d), direction d = frame * local_dirs[k], tnear = kSpawnTnear,
// results in the caller's order even though they are traced in another): the generic calls on
// those rays agree bit for bit.
TEST(RayCaster, VertexRaysAreTheDocumentedRays) {
  const Mesh m = make_torus(1.0f, 0.4f, 32, 16);
  const VertexData d = vertex_data(m);
  const std::vector<V> dirs = cosine_hemisphere_samples(77, 12);
  for (RayBatching b : kBoth) {
    const RayCaster rc = make_caster(m, b);
    std::vector<V> origins, world;
    for (std::size_t v = 0; v < d.positions.size(); ++v)
      for (const V& s : dirs) {
        world.push_back(d.frames[v] * s);
        origins.push_back(spawn_origin(d.positions[v], d.normals[v], d.errors[v], world.back()));
      }
    std::vector<std::uint8_t> vis(origins.size());
    rc.occluded(origins.data(), world.data(), origins.size(), kSpawnTnear, vis.data());
    EXPECT_EQ(visibility(rc, d, dirs), vis) << name(b);
    EXPECT_GT(std::count(vis.begin(), vis.end(), 0), long(vis.size() / 20));
    std::vector<RayHit> h(origins.size());
    rc.intersect(origins.data(), world.data(), origins.size(), kSpawnTnear, h.data());
    const auto vh = hits(rc, d, dirs);
    std::size_t mismatched = 0;
    for (std::size_t i = 0; i < h.size(); ++i)
      mismatched += h[i].prim != vh[i].prim || h[i].u != vh[i].u || h[i].v != vh[i].v;
    EXPECT_EQ(mismatched, 0u) << name(b);
  }
}

// ---- Ray origins near other surfaces, and no self-intersection ----

// Mesh a plus mesh b (b's indices shifted).
Mesh combined(const Mesh& a, const Mesh& b) {
  Mesh m = a;
  m.clear_frames();
  const auto base = static_cast<std::uint32_t>(a.positions.size());
  m.positions.insert(m.positions.end(), b.positions.begin(), b.positions.end());
  for (auto t : b.triangles) m.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  return m;
}

// Fraction of escaping rays of vertices [begin, end).
double visible_fraction(const std::vector<std::uint8_t>& vis, std::size_t S, std::size_t begin,
                        std::size_t end) {
  const long n = std::count(vis.begin() + long(begin * S), vis.begin() + long(end * S), 1);
  return double(n) / double((end - begin) * S);
}

// A thin shell: a closed sphere and, inside it, the same sphere scaled about the centre so that
// the gap is 4e-5 of the bounding-box diagonal (the scaled polyhedron is strictly inside the
// outer one, every face a parallel copy 1.4e-4 below). The outer vertices see the whole sky
// above their tangent planes; the inner ones are enclosed and see none of it. An offset of
// 1e-4 of the diagonal (the former rule) starts the inner rays outside the outer sphere: they
// all escaped (measured 100% visible before, 0% now).
TEST(RayCaster, ThinShellInsideClosedSphereSeesNothing) {
  const Mesh outer = make_sphere(4, 1.0f);
  const double diagonal = 2 * std::sqrt(3.0);
  const double gap = 4e-5 * diagonal;
  Mesh inner = outer;
  for (V& p : inner.positions) p *= float(1 - gap);
  const VertexData d = vertex_data(combined(outer, inner));
  const std::size_t nv = outer.positions.size();
  const std::vector<V> dirs = cosine_hemisphere_samples(256, 3);
  for (RayBatching b : kBoth) {
    const RayCaster rc = make_caster(combined(outer, inner), b);
    const auto vis = visibility(rc, d, dirs);
    EXPECT_EQ(visible_fraction(vis, dirs.size(), 0, nv), 1.0) << name(b) << ": outer sphere";
    EXPECT_EQ(visible_fraction(vis, dirs.size(), nv, 2 * nv), 0.0) << name(b) << ": inner sphere";
    const auto h = hits(rc, d, dirs);
    std::size_t on_outer = 0;
    for (std::size_t i = nv * dirs.size(); i < h.size(); ++i)
      on_outer += h[i].prim != RayHit::kNoHit && h[i].prim < outer.triangles.size();
    EXPECT_EQ(on_outer, nv * dirs.size()) << name(b) << ": inner rays end on the outer sphere";
  }
}

// A narrow gap: a ground square [-1, 1]^2 and a parallel plate [-0.5, 0.5]^2 facing it from a
// height of 1e-5 of the diagonal (a tenth of the former offset, 1e-4 x diagonal, which started
// the ground's rays above the plate and the plate's below the ground: both saw the whole sky).
// The ground's blocked fraction is the plate's projected solid angle / pi (the closed form of
// host/mesh/mesh_gen.h, exact at any height): ~1 under the plate, 0.5 on its rim, ~0 away from it.
// The plate's vertices look down at the ground and see nothing.
TEST(RayCaster, NarrowGapBetweenPlatesBlocksWhatTheClosedFormSays) {
  PlaneOccluderParams params;
  params.ground_half_size = 1.0f;
  params.ground_segments = 32;
  params.occluder_half_size = 0.5f;
  params.occluder_segments = 8;
  params.occluder_height = float(1e-5 * std::sqrt(8.0));
  const Mesh m = make_plane_occluder(params);
  const VertexData d = vertex_data(m);
  const std::size_t ground = 33 * 33;
  const int S = 1024;
  const std::vector<V> dirs = cosine_hemisphere_samples(S, 9);
  for (RayBatching b : kBoth) {
    const RayCaster rc = make_caster(m, b);
    const auto vis = visibility(rc, d, dirs);
    std::size_t under = 0;
    for (std::size_t v = 0; v < ground; ++v) {
      const V p = d.positions[v];
      const double expected = plane_occluder_projected_solid_angle(params, p.x(), p.y()) / kPi;
      const double blocked = 1 - visible_fraction(vis, S, v, v + 1);
      // 5 binomial sigmas (as PlaneOccluderBlocksProjectedSolidAngle), at least one ray.
      const double sigma = std::sqrt(std::max(expected * (1 - expected), 1.0 / S) / S);
      EXPECT_NEAR(blocked, expected, 5 * sigma) << name(b) << " ground vertex at " << p.transpose();
      if (std::max(std::abs(p.x()), std::abs(p.y())) < 0.45f) {
        ++under;
        EXPECT_GT(expected, 0.999);
      }
    }
    EXPECT_EQ(under, 15u * 15u);  // grid spacing 1/16: x, y in {-7/16, ..., 7/16}
    EXPECT_EQ(visible_fraction(vis, S, ground, d.positions.size()), 0.0) << name(b) << ": plate";
  }
}

// No self-intersection: on closed convex meshes every ray whose direction is above the vertex's
// tangent plane escapes, including grazing ones, at every scale and away from the coordinate
// origin. Meshes: icospheres (3 and 5 subdivisions) and boxes (2 and 8 segments: sharp 90-degree
// edges and corners, where the angle-weighted normal is 45 and 55 degrees from the faces), at
// scales 1e-3, 1, 1e3, centred and moved off the origin by about their size (1.05 radii), with
// compute_frames' normals (not exact ones). Directions: 4096 uniform ones over the hemisphere (frames turned per
// vertex), plus per vertex 8 azimuths at elevations 1e-2, 1e-3 and 1e-4 rad above the tangent
// plane, and for the boxes, directions along each face through the vertex at elevation 1e-3
// above that face (the rays that graze a triangle of the vertex's own one-ring).
TEST(RayCaster, ConvexMeshesHaveNoSelfIntersectionAtAnyScale) {
  struct Case {
    const char* name;
    Mesh mesh;
    V half;  // a box's half extents (zero for a sphere)
  };
  const std::vector<Case> cases = {{"sphere 3", make_sphere(3, 1.0f), V::Zero()},
                                   {"sphere 5", make_sphere(5, 1.0f), V::Zero()},
                                   {"box 2", make_box(V(1.0f, 0.7f, 0.4f), 2), V(1.0f, 0.7f, 0.4f)},
                                   {"box 8", make_box(V::Ones(), 8), V::Ones()}};
  const std::vector<V> uniform = uniform_hemisphere_samples(4096, 21);
  for (const Case& c : cases) {
    for (float s : {1e-3f, 1.0f, 1e3f}) {
      for (float shift : {0.0f, 0.37f}) {
        Mesh m = scaled(c.mesh, s);
        for (V& p : m.positions) p += V(shift, -0.6f * shift, 0.8f * shift) * (2 * s);
        const VertexData d = vertex_data(m);
        const RayCaster rc(m);
        const auto vis = visibility(rc, d, uniform);
        EXPECT_EQ(std::count(vis.begin(), vis.end(), 0), 0)
            << c.name << ", scale " << s << ", shift " << shift;
        // Grazing directions, world space, cast through the generic call with the same origins.
        std::vector<V> origins, world;
        for (std::size_t v = 0; v < m.positions.size(); ++v) {
          const V n = d.normals[v], t = d.frames[v].col(0), bt = d.frames[v].col(1);
          auto add = [&](const V& dir) {
            if (!(dir.dot(n) > 0)) return;  // above the tangent plane only
            world.push_back(dir);
            origins.push_back(spawn_origin(d.positions[v], n, d.errors[v], dir));
          };
          for (float e : {1e-2f, 1e-3f, 1e-4f})
            for (int k = 0; k < 8; ++k) {
              const float a = float(k) * float(kPi) / 4;
              add((std::cos(e) * (std::cos(a) * t + std::sin(a) * bt) + std::sin(e) * n)
                      .normalized());
            }
          for (int axis = 0; axis < 3; ++axis) {  // the box faces through v
            const float q = c.mesh.positions[v][axis];
            if (c.half[axis] == 0 || std::abs(q) != c.half[axis]) continue;
            V fn = V::Zero();
            fn[axis] = q > 0 ? 1.0f : -1.0f;
            for (int k = 0; k < 16; ++k) {
              const float a = float(k) * float(kPi) / 8;
              V in_face = V::Zero();
              in_face[(axis + 1) % 3] = std::cos(a);
              in_face[(axis + 2) % 3] = std::sin(a);
              add((std::cos(1e-3f) * in_face + std::sin(1e-3f) * fn).normalized());
            }
          }
        }
        std::vector<std::uint8_t> gv(world.size(), 7);
        rc.occluded(origins.data(), world.data(), world.size(), kSpawnTnear, gv.data());
        EXPECT_EQ(std::count(gv.begin(), gv.end(), 0), 0)
            << c.name << ", scale " << s << ", shift " << shift << ": grazing rays blocked of "
            << world.size();
      }
    }
  }
}

// ---- Closest hits ----

// Rays from inside a box: the reported triangle and barycentrics reproduce the hit point
// origin + t dir, which lies on the face the ray leaves through. Tolerance: coordinates are
// O(1), so float rounding of the interpolation and of Embree's t is a few 1e-7; 2e-6 is ~16 ulps.
TEST(RayCaster, ClosestHitsReproduceHitPoints) {
  constexpr float kHitPointTolerance = 2e-6f;
  const Mesh m = make_box(Eigen::Vector3f::Ones(), 4);
  const std::vector<V> dirs = sphere_dirs(1024);
  for (RayBatching b : kBoth) {
    const RayCaster rc = make_caster(m, b);
    for (const V& origin : {V(0, 0, 0), V(0.3f, -0.6f, 0.2f)}) {
      const std::vector<V> origins(dirs.size(), origin);
      std::vector<RayHit> h(dirs.size());
      std::vector<float> t(dirs.size());
      rc.intersect(origins.data(), dirs.data(), dirs.size(), 0.0f, h.data(), t.data());
      for (std::size_t i = 0; i < dirs.size(); ++i) {
        ASSERT_NE(h[i].prim, RayHit::kNoHit);
        ASSERT_LT(h[i].prim, m.triangles.size());
        EXPECT_GE(h[i].u, 0.0f);
        EXPECT_GE(h[i].v, 0.0f);
        EXPECT_LE(h[i].u + h[i].v, 1.0f + 1e-6f);
        const V p = origin + t[i] * dirs[i];
        EXPECT_LT((interpolate(m, h[i]) - p).norm(), kHitPointTolerance) << name(b) << " ray " << i;
        // The exit face: the axis where the ray meets |coordinate| = 1 first.
        Eigen::Index axis;
        (V::Ones() - origin.cwiseProduct(dirs[i].cwiseSign()))
            .cwiseQuotient(dirs[i].cwiseAbs())
            .minCoeff(&axis);
        const auto& tri = m.triangles[h[i].prim];
        const V n = (m.positions[tri[1]] - m.positions[tri[0]])
                        .cross(m.positions[tri[2]] - m.positions[tri[0]]);
        EXPECT_GT(n[axis] * dirs[i][axis], 0.0f) << "outward normal of the exit face";
      }
    }
  }
}

// From the plane-occluder's ground: a ray is blocked exactly when it has a closest hit, which
// lies on the occluder (triangles after the ground's), at height h, ahead along the ray.
TEST(RayCaster, VertexHitsAgreeWithVisibilityAndGeometry) {
  const PlaneOccluderParams params;
  const Mesh m = make_plane_occluder(params);
  const VertexData d = vertex_data(m);
  const std::size_t ground_triangles = 2 * 32 * 32;
  const std::vector<V> dirs = cosine_hemisphere_samples(512, 3);
  for (RayBatching b : kBoth) {
    const RayCaster rc = make_caster(m, b);
    const auto vis = visibility(rc, d, dirs);
    const auto h = hits(rc, d, dirs);
    std::size_t hit_count = 0;
    for (std::size_t v = 0; v < 33 * 33; v += 7) {
      for (std::size_t k = 0; k < dirs.size(); ++k) {
        const std::size_t i = v * dirs.size() + k;
        const V origin =
            spawn_origin(d.positions[v], d.normals[v], d.errors[v], d.frames[v] * dirs[k]);
        ASSERT_EQ(vis[i] == 0, h[i].prim != RayHit::kNoHit) << name(b) << " vertex " << v;
        if (h[i].prim == RayHit::kNoHit) continue;
        ++hit_count;
        EXPECT_GE(h[i].prim, ground_triangles);
        const V p = interpolate(m, h[i]);
        EXPECT_NEAR(p.z(), params.occluder_height, 1e-6f);
        const V dir = d.frames[v] * dirs[k];
        const V along = p - origin;
        EXPECT_LT(along.cross(dir).norm(), 1e-5f * along.norm()) << "hit point off the ray";
        EXPECT_GT(along.dot(dir), 0.0f);
      }
    }
    EXPECT_GT(hit_count, 2000u);  // measured 4452: most sampled vertices are near the occluder
  }
}

// ---- Invariance ----

// Scaling the scene scales the origins' offset (an error bound of the coordinates), so the rays
// are the same relative to the mesh and the visibility bytes agree. Scaling by 1e-3 or 1e4 is not exact in binary, so a ray that passes
// within float rounding (~1e-7 relative) of a silhouette edge may flip; measured: none of the
// 3e5 rays per scene. Bound: 1e-4 of the rays (~30), while a systematic error flips far more
// (an absolute offset of 3.5e-4 fails this test).
TEST(RayCaster, VisibilityIsScaleInvariant) {
  const std::vector<V> dirs = cosine_hemisphere_samples(256, 8);
  for (const Mesh& base : {make_plane_occluder(), make_torus(1.0f, 0.4f, 48, 24)}) {
    const VertexData d0 = vertex_data(base);
    const auto ref = visibility(RayCaster(base), d0, dirs);
    const long blocked = std::count(ref.begin(), ref.end(), 0);
    EXPECT_GT(blocked, long(ref.size() / 20));  // the scene really blocks rays
    for (float s : {1e-3f, 1e4f}) {
      const Mesh m = scaled(base, s);
      const VertexData d = vertex_data(m);
      const auto vis = visibility(RayCaster(m), d, dirs);
      const std::size_t diff = count_different(ref, vis);
      std::printf("  scale %g: %zu of %zu rays differ\n", double(s), diff, ref.size());
      EXPECT_LE(double(diff), 1e-4 * double(ref.size())) << "scale " << s;
    }
  }
}

// Packets and streams are two ways of handing the same rays to Embree: identical answers.
TEST(RayCaster, PacketsAndStreamsAgree) {
  // S = 100 is not a multiple of the packet width or the stream chunk: partial packets and
  // packets spanning two vertices are exercised.
  for (int s : {100, 1024}) {
    const std::vector<V> dirs = cosine_hemisphere_samples(s, 21);
    for (const Mesh& m : {make_torus(), make_plane_occluder()}) {
      const VertexData d = vertex_data(m);
      const RayCaster packets = make_caster(m, RayBatching::kPackets);
      const RayCaster streams = make_caster(m, RayBatching::kStreams);
      EXPECT_EQ(packets.batching(), RayBatching::kPackets);
      EXPECT_EQ(streams.batching(), RayBatching::kStreams);
      EXPECT_TRUE(packets.packet_width() == 8 || packets.packet_width() == 16);
      EXPECT_EQ(visibility(packets, d, dirs), visibility(streams, d, dirs));
      const auto hp = hits(packets, d, dirs), hs = hits(streams, d, dirs);
      ASSERT_EQ(hp.size(), hs.size());
      std::size_t mismatched = 0;
      for (std::size_t i = 0; i < hp.size(); ++i)
        mismatched += hp[i].prim != hs[i].prim || hp[i].u != hs[i].u || hp[i].v != hs[i].v;
      EXPECT_EQ(mismatched, 0u);
    }
  }
}

// Several threads querying one caster at once, each on its own slice, reproduce the
// single-threaded bytes.
TEST(RayCaster, MultithreadedMatchesSingleThreaded) {
  const Mesh m = make_torus();
  const VertexData d = vertex_data(m);
  const std::vector<V> dirs = cosine_hemisphere_samples(256, 6);
  for (RayBatching b : kBoth) {
    const RayCaster rc = make_caster(m, b);
    const auto ref_vis = visibility(rc, d, dirs);
    const auto ref_hits = hits(rc, d, dirs);
    const std::size_t nv = d.positions.size(), threads = 4;
    std::vector<std::uint8_t> vis(ref_vis.size(), 7);
    std::vector<RayHit> hit(ref_hits.size());
    std::vector<std::thread> pool;
    for (std::size_t t = 0; t < threads; ++t)
      pool.emplace_back([&, t] {
        // Interleaved small slices so the threads really overlap in time.
        for (std::size_t v0 = t * 16; v0 < nv; v0 += threads * 16) {
          const std::size_t v1 = std::min(nv, v0 + 16);
          rc.vertex_visibility(d.positions, d.normals, d.errors, d.frames, v0, v1, dirs,
                               vis.data() + v0 * dirs.size());
          rc.vertex_hits(d.positions, d.normals, d.errors, d.frames, v0, v1, dirs,
                         hit.data() + v0 * dirs.size());
        }
      });
    for (auto& th : pool) th.join();
    EXPECT_EQ(vis, ref_vis) << name(b);
    std::size_t mismatched = 0;
    for (std::size_t i = 0; i < hit.size(); ++i)
      mismatched +=
          hit[i].prim != ref_hits[i].prim || hit[i].u != ref_hits[i].u || hit[i].v != ref_hits[i].v;
    EXPECT_EQ(mismatched, 0u) << name(b);
  }
}

// Embree reading the mesh's triangles and positions in place (share_triangles,
// share_vertices), or building the compact hierarchy (compact), gives the copying caster's
// visibility and closest hits bit for bit. Positions are shared only with room for Embree's
// padding after the last one.
TEST(RayCaster, SharedBuffersAndCompactSceneGiveTheCopiesResults) {
  const std::vector<V> dirs = cosine_hemisphere_samples(100, 4);
  for (Mesh m : {make_torus(), make_plane_occluder()}) {
    const VertexData d = vertex_data(m);
    const RayCaster copied(m);
    std::vector<RayCasterOptions> variants(3);
    variants[0].share_triangles = true;
    variants[1].share_vertices = true;
    variants[2].compact = true;
    for (std::size_t i = 0; i < variants.size(); ++i) {
      SCOPED_TRACE(i);
      Mesh local = m;
      local.positions.shrink_to_fit();
      if (i == 1) {
        const RayCaster tight(local, variants[i]);
        EXPECT_FALSE(tight.shares_vertices());  // no room for the padding: copied
        local.positions.reserve(local.positions.size() + 1);
      }
      const RayCaster other(local, variants[i]);
      EXPECT_EQ(other.shares_vertices(), i == 1);
      EXPECT_EQ(visibility(other, d, dirs), visibility(copied, d, dirs));
      const auto hc = hits(copied, d, dirs), ho = hits(other, d, dirs);
      ASSERT_EQ(hc.size(), ho.size());
      std::size_t mismatched = 0, hit = 0;
      for (std::size_t k = 0; k < hc.size(); ++k) {
        mismatched += hc[k].prim != ho[k].prim || hc[k].u != ho[k].u || hc[k].v != ho[k].v;
        hit += hc[k].prim != RayHit::kNoHit;
      }
      EXPECT_EQ(mismatched, 0u);
      EXPECT_GT(hit, 0u);  // the comparison covers real hits
    }
  }
}

// The mesh is copied: destroying it after construction changes nothing.
TEST(RayCaster, MeshIsCopied) {
  auto m = std::make_unique<Mesh>(make_box());
  const RayCaster rc(*m);
  m.reset();
  const V origin(0, 0, 0), dir(0, 0, 1);
  std::uint8_t vis = 7;
  rc.occluded(&origin, &dir, 1, 0.0f, &vis);
  EXPECT_EQ(vis, 0);
}

}  // namespace
}  // namespace prt

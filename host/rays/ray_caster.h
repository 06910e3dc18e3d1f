// Embree 3 ray casting against a mesh: the only place in the project that includes Embree.
//
// Scene: one RTC_GEOMETRY_TYPE_TRIANGLE geometry (geometry id 0) holding a copy of the mesh's
// positions and triangles or reading them in place (RayCasterOptions), so primitive ids are
// triangle indices. Built with
// RTC_BUILD_QUALITY_HIGH (spatial-split SAH: the bake casts ~10^8 rays or more per build, so a
// slower build that speeds up traversal pays for itself) and
// RTC_SCENE_FLAG_ROBUST (no accuracy-reducing shortcuts; see Watertightness). Both faces of every triangle block and report hits (Embree's default build has no
// back-face culling; the constructor checks that).
//
// Query batching (RayBatching): Embree offers packets (rtcOccluded16/8 and rtcIntersect16/8,
// SIMD over 16 or 8 rays, the width chosen from what the device runs natively) and streams
// (rtcOccluded1M / rtcIntersect1M over arrays of single rays, which Embree may reorder and
// re-packetise). Both give the same answers (tests/rays/ray_caster_test.cpp); they differ only in
// speed. kDefaultBatching is the one measured faster on the development machine (see its
// comment). The rays of one vertex share an origin; they are traced with their directions
// sorted along a space-filling curve and flagged coherent to Embree, which is worth 1.3x
// (occlusion) and 1.8x (closest hit) over tracing them in the samples' own order (results still
// land in the caller's order; ray_caster.cpp has the numbers).
//
// Watertightness: RTC_SCENE_FLAG_ROBUST makes rays through an edge shared by two triangles hit
// one of them (tested: without the flag ~5% of rays aimed at the edges of a fine sphere leak).
// Rays through a vertex shared by several triangles can still slip through (~1.5% of rays
// aimed exactly at the vertices of a 6-times subdivided icosphere); a ray in a generic direction
// essentially never passes exactly through a vertex (0 leaks in 4 million random rays).
//
// Thread safety: the scene is committed in the constructor and never changed, and every query
// uses its own RTCIntersectContext on the caller's stack, so any number of threads may query
// one RayCaster at once (on disjoint outputs).
//
// Errors: Embree reports errors through a device callback. Throwing from that callback would
// unwind through Embree's C interface, so the callback only records the message (per thread,
// as Embree reports errors per thread) and every API call that can fail is followed by a check
// that throws std::runtime_error("Embree: <call>: <error code>: <message>").
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "host/mesh/mesh.h"

namespace prt {

// A closest hit: the triangle and the barycentric coordinates (u, v) of the hit point, with
// p = (1 - u - v) p0 + u p1 + v p2 in triangle order (Embree's convention). prim == kNoHit for a
// ray that escapes (u = v = 0 then). 12 bytes, no padding: kernels/prt_shared.h's PrtRayHit is
// its device image.
struct RayHit {
  static constexpr std::uint32_t kNoHit = 0xffffffffu;
  std::uint32_t prim = kNoHit;
  float u = 0, v = 0;
};
static_assert(sizeof(RayHit) == 12, "RayHit is copied to OpenCL devices as PrtRayHit");

// How queries are handed to Embree (see the file comment). Same results, different speed.
enum class RayBatching {
  kPackets,  // rtcOccluded16/8, rtcIntersect16/8 over consecutive rays
  kStreams,  // rtcOccluded1M, rtcIntersect1M over chunks of consecutive rays
};

// The default: packets, measured faster for occlusion (the bake's bulk of rays) and equal for
// closest hits (docs/bake.md, "Kernel and ray timings").
inline constexpr RayBatching kDefaultBatching = RayBatching::kPackets;

// ---- Ray origins: leaving a surface without hitting it again ----
//
// A ray that leaves a point on the mesh must not hit the triangles that point lies on (self-
// intersection "acne"), and must not start beyond anything else (a ray that starts past a
// nearby surface sees through it). The rule is Wachter and Binder's ("A Fast and Robust Method
// for Avoiding Self-Intersection", Ray Tracing Gems, 2019, ch. 6), in the form of pbrt-v4's
// OffsetRayOrigin: the origin moves off the surface along the geometric normal n_g by the
// floating-point error bound of the point, no further:
//     offset = dot(|n_g|, p_error) n_g,   negated when dot(n_g, dir) < 0,
//     origin = p + offset, each coordinate then rounded one float further from the surface
//              (nextafter in the direction of its offset component),
// and no hit is ignored (tnear = kSpawnTnear = 0). The offset is a few dozen ulps of the
// coordinates (1.1e-6 to 3.3e-6 of a unit sphere's radius), not a fraction of the scene's size,
// so only a surface closer than that is skipped: a shell 4e-5 of the diagonal under another,
// or two plates 1e-5 of the diagonal apart, shadow each other as they should
// (tests/rays/ray_caster_test.cpp ThinShell*, NarrowGap*), and a ray along the wall of a concave
// crease hits the wall.
//
// Error bound (p_error). Embree intersects a triangle after translating its vertices by the
// ray origin, in float: for the triangles through the origin point, that subtraction and the
// cross and dot products that follow (which mix the axes) are exact to a few ulps of the
// largest coordinate involved, and the point itself is a float rounding of its exact position
// (interpolated from a triangle's vertices: pbrt's bound gamma(7) sum_i |b_i p_i|, at most
// gamma(7) max_i |p_i|). One bound covers both, the same on every axis: gamma(kSpawnErrorUlps)
// times the largest |coordinate| (any axis) over the vertices of the triangles the point lies on:
//   - at a vertex, its one-ring (every triangle that uses it; the vertex alone if none does):
//     vertex_spawn_errors. The one-ring and not the vertex alone, because a vertex at the
//     coordinate origin has |p| = 0 while Embree's arithmetic on its triangles still rounds at
//     the scale of their edges;
//   - at a point inside triangle t (a ray's hit point): triangle_spawn_error, over t's vertices.
// Not per axis, because a plane whose coordinates on one axis are all exactly 0 (z = 0 through
// the coordinate origin) would get no offset at all, and Embree accepts a hit at exactly t =
// tnear (its depth test is t >= tnear): a ray from a point exactly on its own plane is blocked
// by it (measured: every ray from the plane-occluder's ground).
// gamma(n) = n u / (1 - n u), u = 2^-24 (Higham's notation, as pbrt's). Scale-invariant: the
// bound scales with the coordinates, so a mesh scaled by 1e-3 or 1e3 casts the same rays
// relative to its size (float rounding aside). Embree itself resolves only coordinates of
// moderate size: callers give a RayCaster meshes inside host/mesh/mesh_scale.h's range.
//
// Geometric normal. At a hit point it is the hit triangle's own (unit) normal: the point lies
// on that plane only. At a vertex it is the vertex's shading normal, as the bake passes it:
// the angle-weighted mean of its triangles' normals (host/mesh/mesh_frames.h), a positive
// combination of them, so at a convex vertex the origin is above the plane of every triangle
// around it and no ray in the hemisphere can reach one of them (a ray from above all those
// planes enters the solid below them only along a direction below all of them, i.e. below the
// normal's horizon). The hemisphere the bake samples is that normal's, so vertex rays are never
// flipped below the surface. A ray that leaves below the plane of a triangle around its origin
// (grazing rays at a curved vertex, most rays along a concave crease) hits that triangle a
// distance ~offset / |dot(dir, n_f)| away: real self-shadowing, since it goes into the surface.
//
// Why kSpawnErrorUlps = 32: measured by a sweep of the factor (icospheres of 3, 4 and 5
// subdivisions and boxes of 2 and 16 segments with compute_frames' normals, at scales 1e-3, 1
// and 1e3, centred and moved 1 and 8.5 radii off the origin; 512 uniform directions per vertex
// plus 64 at 1e-2 to 1e-5 rad above the tangent plane), a blocked ray above a convex mesh's
// tangent plane (acne) appears at 8 ulps (15 rays, one sphere) and never at 16 or more; on the
// Stanford bunny, spot, the teapot and fandisk (128 directions per vertex) no ray hits a
// triangle of its own vertex's one-ring from above that triangle's plane at any factor down to
// 2 ulps. 32 is twice the smallest clean factor; the offset at a unit sphere is then at most
// 3.3e-6 (|n|_1 <= sqrt 3 times gamma(32)), 1/42 of the thin shell's gap.
inline constexpr int kSpawnErrorUlps = 32;
inline constexpr float kSpawnTnear = 0.0f;

// gamma(n) = n u / (1 - n u), u = 2^-24: the relative rounding error bound of n float
// operations.
float spawn_gamma(int n);

// The spawn error bound of every vertex of `mesh` (see Ray origins): gamma(kSpawnErrorUlps)
// times the largest |coordinate| of the vertices of its triangles, on every axis. Precondition:
// triangle indices < positions.size() (InternalError otherwise). O(V + F).
std::vector<Eigen::Vector3f> vertex_spawn_errors(const Mesh& mesh);
// The same bounds, one float a vertex (the value every axis of vertex_spawn_errors holds): a
// third of the memory for a caller that expands them for a few vertices at a time.
std::vector<float> vertex_spawn_error_bounds(const Mesh& mesh);

// The spawn error bound of a point inside triangle `triangle` of `mesh`: gamma(kSpawnErrorUlps)
// times the largest |coordinate| of its three vertices, on every axis. Precondition: a valid
// triangle (InternalError otherwise).
Eigen::Vector3f triangle_spawn_error(const Mesh& mesh, std::uint32_t triangle);

// The origin of a ray leaving surface point p along dir (see Ray origins): p moved by
// dot(|n_g|, p_error) along n_g (unit), to the side dir leaves towards (n_g's when
// dot(n_g, dir) = 0), then rounded one float further from the surface on every axis the
// offset moves. p_error >= 0 per axis; p_error = 0 gives p itself. Only the side of dir
// matters: a ray reflected off an opaque surface's front should pass the front's direction
// (the shading normal), so that a reflected direction below the geometric plane (shading and
// geometric normals differ) starts in front and hits the surface rather than passing through
// it (host/bake/reference.h). The vertex rays need no such care: their directions are in the
// hemisphere of the normal they are offset along.
Eigen::Vector3f spawn_origin(const Eigen::Vector3f& p, const Eigen::Vector3f& n_g,
                             const Eigen::Vector3f& p_error, const Eigen::Vector3f& dir);

struct RayCasterOptions {
  RayBatching batching = kDefaultBatching;
  // Passed to rtcNewDevice (e.g. "threads=4,verbose=1"); empty means Embree's defaults (BVH
  // builds use every core). A configuration Embree rejects is a std::runtime_error.
  std::string embree_config;
  // Upper bound on the memory Embree allocates for this scene (buffers and BVH), in bytes;
  // 0 = unlimited. Exceeding it is a std::runtime_error with Embree's message, not an
  // out-of-memory crash halfway through a bake.
  std::size_t memory_limit_bytes = 0;
  // Embree reads the mesh's triangles in place instead of a copy (12 bytes per triangle less):
  // the mesh must then outlive the caster with its triangles unchanged.
  bool share_triangles = false;
  // Embree reads the mesh's positions in place instead of a copy (12 bytes per vertex less)
  // when their vector's capacity holds at least one vertex more than its size: Embree loads
  // every vertex with one 16-byte read, 4 bytes past the last one's end, which must be memory
  // of the buffer. A vector without that room is copied (with the padding) as without the
  // option. Shared, the mesh must outlive the caster with its positions unchanged and not
  // reallocated.
  bool share_vertices = false;
  // false: vertex_errors() stays empty (a caller that keeps vertex_spawn_error_bounds instead
  // saves 12 bytes per vertex).
  bool vertex_errors = true;
  // A hierarchy of Embree's fast low-quality (Morton) build, which traces slower: for a caster
  // that casts a few thousand rays, where the build is the cost. The same hits and visibility
  // (only the traversal differs). Embree's RTC_SCENE_FLAG_COMPACT is not set: with it, this
  // Embree 3's 16-wide occlusion packets never returned on the tests' torus (sanitizer build).
  bool compact = false;
};

class RayCaster {
 public:
  // Builds the BVH of `mesh` (positions and triangles; copied, so the mesh may change or go
  // away afterwards, unless options.share_triangles or share_vertices; frames are not used). Throws
  // InputError("mesh", ...) for a mesh without vertices or triangles, a triangle index >=
  // positions.size(), or a non-finite position;
  // std::runtime_error with Embree's message when Embree fails (bad embree_config, memory
  // limit, allocation failure). Degenerate triangles are accepted (zero area: no ray in a
  // generic direction hits them).
  explicit RayCaster(const Mesh& mesh, const RayCasterOptions& options = {});
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  // The spawn error bounds of the mesh's own vertices (vertex_spawn_errors of the mesh given
  // to the constructor), indexed like its positions: the `errors` argument of vertex_visibility
  // and vertex_hits when they cast from the mesh's vertices. Empty when the options' vertex_errors
  // is false.
  const std::vector<Eigen::Vector3f>& vertex_errors() const;
  // Whether Embree reads the mesh's positions in place (RayCasterOptions::share_vertices).
  bool shares_vertices() const;
  RayBatching batching() const;
  // Rays per packet in kPackets mode: 16 where the device runs 16-wide natively (AVX-512),
  // else 8.
  int packet_width() const;

  // For every vertex v in [begin, end) and every local direction k: the ray along
  // d = frames[v] * local_dirs[k] from spawn_origin(positions[v], normals[v], errors[v], d),
  // with tnear = kSpawnTnear. visible[(v - begin) * S + k] = 1 when it escapes the mesh, 0 when
  // it is blocked (S = local_dirs.size()). normals[v] is the offset direction (unit): the bake
  // passes the shading normal, whose hemisphere the frames span (see Ray origins above), and
  // errors[v] the vertex's spawn error (vertex_errors() for the mesh's own vertices). A ray that
  // leaves below the plane of a triangle around the vertex hits it: that is real
  // self-shadowing (the origin is above every such plane by the error bound only).
  // positions, normals, errors and frames are indexed by v and need not be the mesh's own
  // vertices. Preconditions (InternalError otherwise): positions, normals, errors and frames
  // have the same size, begin <= end <= positions.size(), visible non-null unless there is
  // nothing to write. local_dirs should be unit vectors (Embree's t is in units of |dir|).
  // S = 0 or begin = end writes nothing.
  // Thread-safe: several threads may call it at once on disjoint outputs.
  void vertex_visibility(const std::vector<Eigen::Vector3f>& positions,
                         const std::vector<Eigen::Vector3f>& normals,
                         const std::vector<Eigen::Vector3f>& errors,
                         const std::vector<Frame>& frames, std::size_t begin, std::size_t end,
                         const std::vector<Eigen::Vector3f>& local_dirs,
                         std::uint8_t* visible) const;

  // Same rays, closest hits: hits[(v - begin) * S + k]. Same preconditions and thread safety.
  void vertex_hits(const std::vector<Eigen::Vector3f>& positions,
                   const std::vector<Eigen::Vector3f>& normals,
                   const std::vector<Eigen::Vector3f>& errors, const std::vector<Frame>& frames,
                   std::size_t begin, std::size_t end,
                   const std::vector<Eigen::Vector3f>& local_dirs, RayHit* hits) const;

  // Generic batches (tests, the reference integrator): n rays with origins and directions
  // (unit, or t is in units of |dir|), each ignoring hits closer than tnear >= 0 and reaching
  // to infinity. visible[i] = 1 when ray i escapes. intersect() also writes the hit distance
  // to t[i] when t is non-null (+infinity for a miss). Preconditions (InternalError
  // otherwise): tnear >= 0 and finite, non-null arrays when n > 0. Thread-safe.
  void occluded(const Eigen::Vector3f* origins, const Eigen::Vector3f* dirs, std::size_t n,
                float tnear, std::uint8_t* visible) const;
  void intersect(const Eigen::Vector3f* origins, const Eigen::Vector3f* dirs, std::size_t n,
                 float tnear, RayHit* hits, float* t = nullptr) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace prt

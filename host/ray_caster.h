// Embree 3 ray casting against a mesh: the only place in the project that includes Embree.
//
// Scene: one RTC_GEOMETRY_TYPE_TRIANGLE geometry (geometry id 0) holding a copy of the mesh's
// positions and triangles, so primitive ids are triangle indices. Built with
// RTC_BUILD_QUALITY_HIGH (spatial-split SAH: the bake casts ~10^8 rays or more per build, so a
// slower build that speeds up traversal pays for itself; measured 0.05 s for the bunny) and
// RTC_SCENE_FLAG_ROBUST (no accuracy-reducing shortcuts; see Watertightness). Both faces of every triangle block and report hits (Embree's default build has no
// back-face culling; the constructor checks that).
//
// Query batching (RayBatching): Embree offers packets (rtcOccluded16/8 and rtcIntersect16/8,
// SIMD over 16 or 8 rays, the width chosen from what the device runs natively) and streams
// (rtcOccluded1M / rtcIntersect1M over arrays of single rays, which Embree may reorder and
// re-packetise). Both give the same answers (tests/ray_caster_test.cpp); they differ only in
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

#include "host/mesh.h"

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

// Per-vertex local frame: columns (tangent, bitangent, normal); local direction s maps to the
// world direction frame * s.
using Frame = Eigen::Matrix3f;

// How queries are handed to Embree (see the file comment). Same results, different speed.
enum class RayBatching {
  kPackets,  // rtcOccluded16/8, rtcIntersect16/8 over consecutive rays
  kStreams,  // rtcOccluded1M, rtcIntersect1M over chunks of consecutive rays
};

// Measured on the development machine (AMD EPYC, AVX-512, so 16-wide packets; Embree 3.13.5;
// one thread, CPU time; Stanford bunny, 69451 triangles, first 4000 vertices x 1024 cosine
// directions = 4.1 M rays per run; 21 interleaved paired runs; the 2 cores were shared with
// other builds, so single runs vary by ~15%):
//   occlusion    packets median 12.3 Mrays/s (best 13.2), streams 11.5 (best 12.6);
//                packets faster in 18 of the 21 pairs
//   closest hit  packets median 11.0 Mrays/s (best 12.7), streams 11.1 (best 12.4): a tie
// Packets win occlusion, the bake's bulk of rays, and tie on closest hits, so they are the
// default. 8-wide packets measured ~12% below 16-wide (an earlier run, same sorted order).
inline constexpr RayBatching kDefaultBatching = RayBatching::kPackets;

struct RayCasterOptions {
  RayBatching batching = kDefaultBatching;
  // Passed to rtcNewDevice (e.g. "threads=4,verbose=1"); empty means Embree's defaults (BVH
  // builds use every core). A configuration Embree rejects is a std::runtime_error.
  std::string embree_config;
  // Upper bound on the memory Embree allocates for this scene (buffers and BVH), in bytes;
  // 0 = unlimited. Exceeding it is a std::runtime_error with Embree's message, not an
  // out-of-memory crash halfway through a bake.
  std::size_t memory_limit_bytes = 0;
};

class RayCaster {
 public:
  // Builds the BVH of `mesh` (positions and triangles; copied, so the mesh may change or go
  // away afterwards; frames are not used). Throws InputError("mesh", ...) for a mesh without
  // vertices or triangles, a triangle index >= positions.size(), or a non-finite position;
  // std::runtime_error with Embree's message when Embree fails (bad embree_config, memory
  // limit, allocation failure). Degenerate triangles are accepted (zero area: no ray in a
  // generic direction hits them).
  explicit RayCaster(const Mesh& mesh, const RayCasterOptions& options = {});
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  // Self-intersection offset: rays start at p + offset() * n and ignore hits closer than
  // offset(). It is a fixed fraction of the bounding-box diagonal, so a mesh scaled by any
  // factor casts the same rays relative to its size and bakes to the same transfer:
  //   offset = max(1e-4 * diagonal, 64 * FLT_EPSILON * max |coordinate|)
  // (the reasons for both constants are in ray_caster.cpp; the bunny gets 2.5e-5, 1/59 of its
  // mean edge). The second term only matters for a mesh
  // far from the origin relative to its size, where float spacing of the coordinates, not the
  // size, limits the precision of hit distances; it scales with the mesh too.
  float offset() const;
  RayBatching batching() const;
  // Rays per packet in kPackets mode: 16 where the device runs 16-wide natively (AVX-512),
  // else 8.
  int packet_width() const;

  // For every vertex v in [begin, end) and every local direction k: the ray from
  // positions[v] + offset() * normals[v] along frames[v] * local_dirs[k], with tnear = offset().
  // visible[(v - begin) * S + k] = 1 when it escapes the mesh, 0 when it is blocked
  // (S = local_dirs.size()). Rays leaving at grazing angles may hit neighbouring triangles:
  // that is real self-shadowing (the offset only prevents hits at the origin itself).
  // positions, normals and frames are indexed by v and need not be the mesh's own vertices.
  // Preconditions (InternalError otherwise): positions, normals and frames have the same size,
  // begin <= end <= positions.size(), visible non-null unless there is nothing to write.
  // local_dirs should be unit vectors (Embree's t is in units of |dir|). S = 0 or begin = end
  // writes nothing.
  // Thread-safe: several threads may call it at once on disjoint outputs.
  void vertex_visibility(const std::vector<Eigen::Vector3f>& positions,
                         const std::vector<Eigen::Vector3f>& normals,
                         const std::vector<Frame>& frames, std::size_t begin, std::size_t end,
                         const std::vector<Eigen::Vector3f>& local_dirs,
                         std::uint8_t* visible) const;

  // Same rays, closest hits: hits[(v - begin) * S + k]. Same preconditions and thread safety.
  void vertex_hits(const std::vector<Eigen::Vector3f>& positions,
                   const std::vector<Eigen::Vector3f>& normals, const std::vector<Frame>& frames,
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

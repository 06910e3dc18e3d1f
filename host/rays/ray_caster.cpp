#include "host/rays/ray_caster.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "host/core/error.h"

namespace prt {
namespace {

// Stream mode hands Embree this many rays per rtcOccluded1M / rtcIntersect1M call: enough to
// amortise the call and let Embree sort and packetise, small enough (48 or 80 bytes a ray) to
// stay in L2 with the outputs (docs/bake.md, "Kernel and ray timings").
constexpr std::size_t kStreamChunk = 1024;

constexpr float kInf = std::numeric_limits<float>::infinity();

// ---- Errors ----

// The message of the last Embree error on this thread: Embree invokes the callback on the
// thread whose call failed and keeps its error code per thread as well.
thread_local std::string t_embree_message;

void record_embree_error(void* /*user*/, RTCError /*code*/, const char* message) {
  t_embree_message = message ? message : "";
}

const char* error_name(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE: return "RTC_ERROR_NONE";
    case RTC_ERROR_UNKNOWN: return "RTC_ERROR_UNKNOWN";
    case RTC_ERROR_INVALID_ARGUMENT: return "RTC_ERROR_INVALID_ARGUMENT";
    case RTC_ERROR_INVALID_OPERATION: return "RTC_ERROR_INVALID_OPERATION";
    case RTC_ERROR_OUT_OF_MEMORY: return "RTC_ERROR_OUT_OF_MEMORY";
    case RTC_ERROR_UNSUPPORTED_CPU: return "RTC_ERROR_UNSUPPORTED_CPU";
    case RTC_ERROR_CANCELLED: return "RTC_ERROR_CANCELLED";
  }
  return "unknown RTCError";
}

// Throws if the last Embree call on this thread failed. rtcGetDeviceError also clears the code.
void check_embree(RTCDevice device, const char* call) {
  const RTCError code = rtcGetDeviceError(device);
  if (code == RTC_ERROR_NONE) return;
  std::string what = std::string("Embree: ") + call + ": " + error_name(code);
  if (!t_embree_message.empty()) what += ": " + t_embree_message;
  t_embree_message.clear();
  throw std::runtime_error(what);
}

// ---- Ray sources: produce rays one at a time, each with the output slot it answers ----

struct RayDesc {
  Eigen::Vector3f origin, dir;
  float tnear;
  std::size_t slot;  // index into the caller's output array
};

// Rays that leave one point in nearby directions traverse nearly the same BVH nodes, so Embree
// runs them faster together (a packet's lanes share node tests; a stream is cut into packets
// in order). Sample sets are low-discrepancy, i.e. consecutive directions are deliberately far
// apart, so the vertex rays are traced in this order instead: the directions sorted along a
// Morton (Z-order) curve over their projection (x, y) onto the tangent plane, which keeps each
// run of 8 or 16 directions in a small solid angle. Only the order of tracing changes; every
// result goes to its own slot; with the coherent flag (VertexRays::kFlags) it speeds both
// queries up (docs/bake.md, "Kernel and ray timings").
std::vector<std::uint32_t> coherent_order(const std::vector<Eigen::Vector3f>& dirs) {
  constexpr int kBits = 10;            // 1024 cells a side: finer than any sensible S needs
  auto spread = [](std::uint32_t x) {  // bits b of x to bits 2b
    std::uint32_t r = 0;
    for (int b = 0; b < kBits; ++b) r |= ((x >> b) & 1u) << (2 * b);
    return r;
  };
  auto cell = [](float c) {
    const float q = (std::clamp(c, -1.0f, 1.0f) + 1.0f) * 0.5f * float((1 << kBits) - 1);
    return static_cast<std::uint32_t>(q + 0.5f);
  };
  std::vector<std::uint64_t> keyed(dirs.size());
  for (std::size_t k = 0; k < dirs.size(); ++k) {
    const std::uint64_t morton = spread(cell(dirs[k].x())) | (spread(cell(dirs[k].y())) << 1);
    keyed[k] = (morton << 32) | k;  // the index breaks ties: a deterministic order
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<std::uint32_t> order(dirs.size());
  for (std::size_t j = 0; j < dirs.size(); ++j) order[j] = static_cast<std::uint32_t>(keyed[j]);
  return order;
}

// Vertices [begin, end) times local directions; slots are vertex-major (the output layout),
// directions within a vertex are traced in coherent_order. Each vertex has two possible
// origins (spawn_origin towards +n and -n); a ray takes the one on the side it leaves to.
class VertexRays {
 public:
  // One origin and sorted directions per run of S rays: coherent by construction, and Embree
  // is told so (the flag pays only on the sorted order: docs/bake.md, "Kernel and ray
  // timings").
  static constexpr RTCIntersectContextFlags kFlags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;

  VertexRays(const std::vector<Eigen::Vector3f>& positions,
             const std::vector<Eigen::Vector3f>& normals,
             const std::vector<Eigen::Vector3f>& errors, const std::vector<Frame>& frames,
             std::size_t begin, const std::vector<Eigen::Vector3f>& dirs)
      : positions_(positions),
        normals_(normals),
        errors_(errors),
        frames_(frames),
        dirs_(dirs),
        order_(coherent_order(dirs)),
        v_(begin) {}

  RayDesc next() {
    if (j_ == 0) {
      const Eigen::Vector3f& n = normals_[v_];
      normal_ = n;
      above_ = spawn_origin(positions_[v_], n, errors_[v_], n);
      below_ = spawn_origin(positions_[v_], n, errors_[v_], -n);
      frame_ = frames_[v_];
    }
    const std::size_t k = order_[j_];
    const Eigen::Vector3f d = frame_ * dirs_[k];
    // The same side test as spawn_origin's.
    RayDesc r{normal_.dot(d) < 0.0f ? below_ : above_, d, kSpawnTnear, base_ + k};
    if (++j_ == dirs_.size()) {
      j_ = 0;
      ++v_;
      base_ += dirs_.size();
    }
    return r;
  }

 private:
  const std::vector<Eigen::Vector3f>& positions_;
  const std::vector<Eigen::Vector3f>& normals_;
  const std::vector<Eigen::Vector3f>& errors_;
  const std::vector<Frame>& frames_;
  const std::vector<Eigen::Vector3f>& dirs_;
  std::vector<std::uint32_t> order_;
  std::size_t v_, j_ = 0, base_ = 0;
  Eigen::Vector3f normal_, above_, below_;
  Frame frame_;
};

// Caller-given rays, in the caller's order.
class ArrayRays {
 public:
  // Nothing is known about arbitrary rays: Embree's default.
  static constexpr RTCIntersectContextFlags kFlags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;

  ArrayRays(const Eigen::Vector3f* origins, const Eigen::Vector3f* dirs, float tnear)
      : origins_(origins), dirs_(dirs), tnear_(tnear) {}
  RayDesc next() {
    RayDesc r{origins_[i_], dirs_[i_], tnear_, i_};
    ++i_;
    return r;
  }

 private:
  const Eigen::Vector3f* origins_;
  const Eigen::Vector3f* dirs_;
  float tnear_;
  std::size_t i_ = 0;
};

// ---- Embree ray layouts ----

void set_ray(RTCRay& ray, const RayDesc& d) {
  ray.org_x = d.origin.x();
  ray.org_y = d.origin.y();
  ray.org_z = d.origin.z();
  ray.tnear = d.tnear;
  ray.dir_x = d.dir.x();
  ray.dir_y = d.dir.y();
  ray.dir_z = d.dir.z();
  ray.time = 0.0f;
  ray.tfar = kInf;
  ray.mask = 0xffffffffu;
  ray.id = 0;
  ray.flags = 0;
}

// RTCRay8 and RTCRay16 share member names; lane i of a packet.
template <class Packet>
void set_ray(Packet& ray, int i, const RayDesc& d) {
  ray.org_x[i] = d.origin.x();
  ray.org_y[i] = d.origin.y();
  ray.org_z[i] = d.origin.z();
  ray.tnear[i] = d.tnear;
  ray.dir_x[i] = d.dir.x();
  ray.dir_y[i] = d.dir.y();
  ray.dir_z[i] = d.dir.z();
  ray.time[i] = 0.0f;
  ray.tfar[i] = kInf;
  ray.mask[i] = 0xffffffffu;
  ray.id[i] = static_cast<unsigned>(i);
  ray.flags[i] = 0;
}

template <int W>
struct PacketTraits;
template <>
struct PacketTraits<8> {
  using Ray = RTCRay8;
  using RayHit = RTCRayHit8;
  static void occluded(const int* valid, RTCScene s, RTCIntersectContext* c, Ray* r) {
    rtcOccluded8(valid, s, c, r);
  }
  static void intersect(const int* valid, RTCScene s, RTCIntersectContext* c, RayHit* r) {
    rtcIntersect8(valid, s, c, r);
  }
};
template <>
struct PacketTraits<16> {
  using Ray = RTCRay16;
  using RayHit = RTCRayHit16;
  static void occluded(const int* valid, RTCScene s, RTCIntersectContext* c, Ray* r) {
    rtcOccluded16(valid, s, c, r);
  }
  static void intersect(const int* valid, RTCScene s, RTCIntersectContext* c, RayHit* r) {
    rtcIntersect16(valid, s, c, r);
  }
};

RayHit to_hit(unsigned geom, unsigned prim, float u, float v) {
  RayHit h;
  if (geom != RTC_INVALID_GEOMETRY_ID) {
    h.prim = prim;
    h.u = u;
    h.v = v;
  }
  return h;
}

// ---- Drivers: n rays from a source, through packets or streams ----
// Embree marks an occluded ray by setting tfar to -infinity.

template <int W, class Source>
void occluded_packets(RTCScene scene, Source& src, std::size_t n, std::uint8_t* out) {
  using T = PacketTraits<W>;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = Source::kFlags;
  alignas(64) typename T::Ray ray{};  // zeroed: inactive lanes of the last packet stay defined
  alignas(64) int valid[W];
  std::size_t slot[W];
  for (std::size_t first = 0; first < n; first += W) {
    const int m = static_cast<int>(std::min<std::size_t>(W, n - first));
    for (int i = 0; i < W; ++i) valid[i] = i < m ? -1 : 0;
    for (int i = 0; i < m; ++i) {
      const RayDesc d = src.next();
      set_ray(ray, i, d);
      slot[i] = d.slot;
    }
    T::occluded(valid, scene, &context, &ray);
    for (int i = 0; i < m; ++i) out[slot[i]] = ray.tfar[i] >= 0.0f;
  }
}

template <int W, class Source>
void intersect_packets(RTCScene scene, Source& src, std::size_t n, RayHit* out, float* t) {
  using T = PacketTraits<W>;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = Source::kFlags;
  alignas(64) typename T::RayHit rh{};
  alignas(64) int valid[W];
  std::size_t slot[W];
  for (std::size_t first = 0; first < n; first += W) {
    const int m = static_cast<int>(std::min<std::size_t>(W, n - first));
    for (int i = 0; i < W; ++i) valid[i] = i < m ? -1 : 0;
    for (int i = 0; i < m; ++i) {
      const RayDesc d = src.next();
      set_ray(rh.ray, i, d);
      slot[i] = d.slot;
      rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
    }
    T::intersect(valid, scene, &context, &rh);
    for (int i = 0; i < m; ++i) {
      out[slot[i]] = to_hit(rh.hit.geomID[i], rh.hit.primID[i], rh.hit.u[i], rh.hit.v[i]);
      if (t) t[slot[i]] = rh.ray.tfar[i];
    }
  }
}

template <class Source>
void occluded_streams(RTCScene scene, Source& src, std::size_t n, std::uint8_t* out) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = Source::kFlags;
  const std::size_t chunk = std::min(n, kStreamChunk);
  std::vector<RTCRay> rays(chunk);
  std::vector<std::size_t> slot(chunk);
  for (std::size_t first = 0; first < n; first += kStreamChunk) {
    const std::size_t m = std::min(kStreamChunk, n - first);
    for (std::size_t i = 0; i < m; ++i) {
      const RayDesc d = src.next();
      set_ray(rays[i], d);
      slot[i] = d.slot;
    }
    rtcOccluded1M(scene, &context, rays.data(), static_cast<unsigned>(m), sizeof(RTCRay));
    for (std::size_t i = 0; i < m; ++i) out[slot[i]] = rays[i].tfar >= 0.0f;
  }
}

template <class Source>
void intersect_streams(RTCScene scene, Source& src, std::size_t n, RayHit* out, float* t) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = Source::kFlags;
  const std::size_t chunk = std::min(n, kStreamChunk);
  std::vector<RTCRayHit> rh(chunk);
  std::vector<std::size_t> slot(chunk);
  for (std::size_t first = 0; first < n; first += kStreamChunk) {
    const std::size_t m = std::min(kStreamChunk, n - first);
    for (std::size_t i = 0; i < m; ++i) {
      const RayDesc d = src.next();
      set_ray(rh[i].ray, d);
      slot[i] = d.slot;
      rh[i].hit.geomID = RTC_INVALID_GEOMETRY_ID;
      rh[i].hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    }
    rtcIntersect1M(scene, &context, rh.data(), static_cast<unsigned>(m), sizeof(RTCRayHit));
    for (std::size_t i = 0; i < m; ++i) {
      out[slot[i]] = to_hit(rh[i].hit.geomID, rh[i].hit.primID, rh[i].hit.u, rh[i].hit.v);
      if (t) t[slot[i]] = rh[i].ray.tfar;
    }
  }
}

// Drops our reference to an Embree object on scope exit, also when a check throws. Embree
// counts references: a buffer set on a geometry, or a geometry attached to a scene, lives on.
template <class Handle, void (*Release)(Handle)>
struct Owned {
  Handle h = nullptr;
  ~Owned() {
    if (h) Release(h);
  }
};

}  // namespace

struct RayCaster::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<Eigen::Vector3f> vertex_errors;
  bool shares_vertices = false;
  RayBatching batching = kDefaultBatching;
  int packet_width = 8;
  std::size_t memory_limit = 0;
  std::atomic<std::int64_t> memory_used{0};

  ~Impl() {
    if (scene) rtcReleaseScene(scene);  // first: frees the BVH through the memory monitor
    if (device) rtcReleaseDevice(device);
  }

  // Embree's memory monitor: called before each allocation (post = false, bytes > 0; returning
  // false cancels it with RTC_ERROR_OUT_OF_MEMORY) and after each release (bytes < 0). Called
  // from Embree's build threads, hence the atomic; concurrent allocations may each pass the
  // test before either is counted, so the limit can be overshot by what is in flight at once.
  static bool monitor(void* user, ssize_t bytes, bool post) {
    auto* self = static_cast<Impl*>(user);
    if (bytes > 0 && !post) {
      const std::int64_t after = self->memory_used.load() + bytes;
      if (after > static_cast<std::int64_t>(self->memory_limit)) return false;
    }
    self->memory_used += bytes;
    return true;
  }

  template <class Source>
  void occluded(Source& src, std::size_t n, std::uint8_t* out) const {
    if (batching == RayBatching::kStreams)
      occluded_streams(scene, src, n, out);
    else if (packet_width == 16)
      occluded_packets<16>(scene, src, n, out);
    else
      occluded_packets<8>(scene, src, n, out);
    check_embree(device, batching == RayBatching::kStreams ? "rtcOccluded1M" : "rtcOccluded8/16");
  }

  template <class Source>
  void intersect(Source& src, std::size_t n, RayHit* out, float* t) const {
    if (batching == RayBatching::kStreams)
      intersect_streams(scene, src, n, out, t);
    else if (packet_width == 16)
      intersect_packets<16>(scene, src, n, out, t);
    else
      intersect_packets<8>(scene, src, n, out, t);
    check_embree(device, batching == RayBatching::kStreams ? "rtcIntersect1M" : "rtcIntersect8/16");
  }
};

namespace {

void validate_mesh(const Mesh& mesh) {
  if (mesh.positions.empty() || mesh.triangles.empty())
    throw InputError("mesh", "is empty (" + std::to_string(mesh.positions.size()) + " vertices, " +
                                 std::to_string(mesh.triangles.size()) +
                                 " triangles): there is nothing to cast rays against");
  if (mesh.positions.size() > std::numeric_limits<std::uint32_t>::max())
    throw InputError("mesh", "has more vertices than 32-bit indices can address");
  for (std::size_t i = 0; i < mesh.positions.size(); ++i)
    if (!mesh.positions[i].allFinite())
      throw InputError("mesh", "vertex " + std::to_string(i) + " has a non-finite position");
  const std::size_t nv = mesh.positions.size();
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    for (std::uint32_t idx : mesh.triangles[t])
      if (idx >= nv)
        throw InputError("mesh", "triangle " + std::to_string(t) + " refers to vertex " +
                                     std::to_string(idx) + ", but there are only " +
                                     std::to_string(nv) + " vertices");
}

}  // namespace

RayCaster::RayCaster(const Mesh& mesh, const RayCasterOptions& options)
    : impl_(std::make_unique<Impl>()) {
  validate_mesh(mesh);
  Impl& im = *impl_;
  im.batching = options.batching;
  im.memory_limit = options.memory_limit_bytes;

  im.device = rtcNewDevice(options.embree_config.empty() ? nullptr : options.embree_config.c_str());
  if (!im.device)
    // No device, so no callback and no message: only the code (Embree 3 has no message query).
    throw std::runtime_error(std::string("Embree: rtcNewDevice(\"") + options.embree_config +
                             "\"): " + error_name(rtcGetDeviceError(nullptr)) +
                             " (is the embree_config option valid?)");
  rtcSetDeviceErrorFunction(im.device, record_embree_error, nullptr);
  if (im.memory_limit > 0) rtcSetDeviceMemoryMonitorFunction(im.device, &Impl::monitor, &im);

  // Back-face culling is a build option of Embree; visibility needs both faces (a point inside
  // a closed mesh sees only back faces).
  if (rtcGetDeviceProperty(im.device, RTC_DEVICE_PROPERTY_BACKFACE_CULLING_ENABLED))
    throw std::runtime_error(
        "Embree: this Embree build culls back faces; visibility needs an Embree built without "
        "EMBREE_BACKFACE_CULLING");
  // A packet width the device does not run natively still works (Embree splits it), but 8-wide
  // is then the sensible size (AVX2, or SSE as two halves).
  im.packet_width =
      rtcGetDeviceProperty(im.device, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED) ? 16 : 8;

  Owned<RTCGeometry, rtcReleaseGeometry> geom;
  geom.h = rtcNewGeometry(im.device, RTC_GEOMETRY_TYPE_TRIANGLE);
  check_embree(im.device, "rtcNewGeometry");

  // Embree reads every vertex with one 16-byte load, so a float3 buffer needs 4 bytes of
  // padding after the last vertex; the index buffer gets the same padding for the same reason.
  const std::size_t nv = mesh.positions.size(), nt = mesh.triangles.size();
  static_assert(sizeof(mesh.positions[0]) == 3 * sizeof(float));
  im.shares_vertices = options.share_vertices && mesh.positions.capacity() > nv;
  if (im.shares_vertices) {
    rtcSetSharedGeometryBuffer(geom.h, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                               mesh.positions.data(), 0, 3 * sizeof(float), nv);
    check_embree(im.device, "rtcSetSharedGeometryBuffer (vertices)");
  } else {
    Owned<RTCBuffer, rtcReleaseBuffer> vb;
    vb.h = rtcNewBuffer(im.device, nv * 3 * sizeof(float) + sizeof(float));
    check_embree(im.device, "rtcNewBuffer (vertices)");
    auto* p = static_cast<float*>(rtcGetBufferData(vb.h));
    for (std::size_t i = 0; i < nv; ++i)
      for (int c = 0; c < 3; ++c) p[3 * i + static_cast<std::size_t>(c)] = mesh.positions[i][c];
    p[3 * nv] = 0.0f;
    rtcSetGeometryBuffer(geom.h, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, vb.h, 0,
                         3 * sizeof(float), nv);
    check_embree(im.device, "rtcSetGeometryBuffer (vertices)");
  }
  if (options.share_triangles) {
    static_assert(sizeof(mesh.triangles[0]) == 3 * sizeof(std::uint32_t));
    rtcSetSharedGeometryBuffer(geom.h, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                               mesh.triangles.data(), 0, 3 * sizeof(std::uint32_t), nt);
    check_embree(im.device, "rtcSetSharedGeometryBuffer (triangles)");
  } else {
    Owned<RTCBuffer, rtcReleaseBuffer> ib;
    ib.h = rtcNewBuffer(im.device, nt * 3 * sizeof(std::uint32_t) + sizeof(std::uint32_t));
    check_embree(im.device, "rtcNewBuffer (triangles)");
    auto* p = static_cast<std::uint32_t*>(rtcGetBufferData(ib.h));
    for (std::size_t t = 0; t < nt; ++t)
      for (int c = 0; c < 3; ++c)
        p[3 * t + static_cast<std::size_t>(c)] = mesh.triangles[t][static_cast<std::size_t>(c)];
    p[3 * nt] = 0;
    rtcSetGeometryBuffer(geom.h, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, ib.h, 0,
                         3 * sizeof(std::uint32_t), nt);
    check_embree(im.device, "rtcSetGeometryBuffer (triangles)");
  }
  const RTCBuildQuality quality = options.compact ? RTC_BUILD_QUALITY_LOW : RTC_BUILD_QUALITY_HIGH;
  rtcSetGeometryBuildQuality(geom.h, quality);
  rtcCommitGeometry(geom.h);
  check_embree(im.device, "rtcCommitGeometry");

  im.scene = rtcNewScene(im.device);
  check_embree(im.device, "rtcNewScene");
  rtcSetSceneFlags(im.scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(im.scene, quality);
  rtcAttachGeometryByID(im.scene, geom.h, 0);
  check_embree(im.device, "rtcAttachGeometryByID");
  rtcCommitScene(im.scene);
  check_embree(im.device, "rtcCommitScene");

  if (options.vertex_errors) im.vertex_errors = vertex_spawn_errors(mesh);
}

RayCaster::~RayCaster() = default;

const std::vector<Eigen::Vector3f>& RayCaster::vertex_errors() const {
  return impl_->vertex_errors;
}
bool RayCaster::shares_vertices() const { return impl_->shares_vertices; }
RayBatching RayCaster::batching() const { return impl_->batching; }
int RayCaster::packet_width() const { return impl_->packet_width; }

namespace {
void check_vertex_args(const std::vector<Eigen::Vector3f>& positions,
                       const std::vector<Eigen::Vector3f>& normals,
                       const std::vector<Eigen::Vector3f>& errors, const std::vector<Frame>& frames,
                       std::size_t begin, std::size_t end, std::size_t n, const void* out) {
  PRT_CHECK(normals.size() == positions.size());
  PRT_CHECK(errors.size() == positions.size());
  PRT_CHECK(frames.size() == positions.size());
  PRT_CHECK(begin <= end && end <= positions.size());
  PRT_CHECK(n == 0 || out != nullptr);
}
}  // namespace

void RayCaster::vertex_visibility(const std::vector<Eigen::Vector3f>& positions,
                                  const std::vector<Eigen::Vector3f>& normals,
                                  const std::vector<Eigen::Vector3f>& errors,
                                  const std::vector<Frame>& frames, std::size_t begin,
                                  std::size_t end, const std::vector<Eigen::Vector3f>& local_dirs,
                                  std::uint8_t* visible) const {
  const std::size_t n = (end - begin) * local_dirs.size();
  check_vertex_args(positions, normals, errors, frames, begin, end, n, visible);
  if (n == 0) return;
  VertexRays src(positions, normals, errors, frames, begin, local_dirs);
  impl_->occluded(src, n, visible);
}

void RayCaster::vertex_hits(const std::vector<Eigen::Vector3f>& positions,
                            const std::vector<Eigen::Vector3f>& normals,
                            const std::vector<Eigen::Vector3f>& errors,
                            const std::vector<Frame>& frames, std::size_t begin, std::size_t end,
                            const std::vector<Eigen::Vector3f>& local_dirs, RayHit* hits) const {
  const std::size_t n = (end - begin) * local_dirs.size();
  check_vertex_args(positions, normals, errors, frames, begin, end, n, hits);
  if (n == 0) return;
  VertexRays src(positions, normals, errors, frames, begin, local_dirs);
  impl_->intersect(src, n, hits, nullptr);
}

void RayCaster::occluded(const Eigen::Vector3f* origins, const Eigen::Vector3f* dirs, std::size_t n,
                         float tnear, std::uint8_t* visible) const {
  PRT_CHECK(std::isfinite(tnear) && tnear >= 0.0f);
  if (n == 0) return;
  PRT_CHECK(origins && dirs && visible);
  ArrayRays src(origins, dirs, tnear);
  impl_->occluded(src, n, visible);
}

void RayCaster::intersect(const Eigen::Vector3f* origins, const Eigen::Vector3f* dirs,
                          std::size_t n, float tnear, RayHit* hits, float* t) const {
  PRT_CHECK(std::isfinite(tnear) && tnear >= 0.0f);
  if (n == 0) return;
  PRT_CHECK(origins && dirs && hits);
  ArrayRays src(origins, dirs, tnear);
  impl_->intersect(src, n, hits, t);
}

// ---- Ray origins ----

float spawn_gamma(int n) {
  const double nu = n * std::ldexp(1.0, -24);
  return static_cast<float>(nu / (1.0 - nu));
}

std::vector<float> vertex_spawn_error_bounds(const Mesh& mesh) {
  const std::size_t nv = mesh.positions.size();
  // own[v]: max |coordinate| of vertex v; ring[v]: the same over its one-ring, v included.
  std::vector<float> own(nv);
  for (std::size_t v = 0; v < nv; ++v) own[v] = mesh.positions[v].cwiseAbs().maxCoeff();
  std::vector<float> ring(own);
  for (const auto& t : mesh.triangles) {
    for (std::uint32_t i : t) PRT_CHECK(i < nv);
    const float m = std::max({own[t[0]], own[t[1]], own[t[2]]});
    for (std::uint32_t i : t) ring[i] = std::max(ring[i], m);
  }
  const float g = spawn_gamma(kSpawnErrorUlps);
  for (float& r : ring) r *= g;
  return ring;
}

std::vector<Eigen::Vector3f> vertex_spawn_errors(const Mesh& mesh) {
  const std::vector<float> bounds = vertex_spawn_error_bounds(mesh);
  std::vector<Eigen::Vector3f> e(bounds.size());
  for (std::size_t v = 0; v < bounds.size(); ++v) e[v].setConstant(bounds[v]);
  return e;
}

Eigen::Vector3f triangle_spawn_error(const Mesh& mesh, std::uint32_t triangle) {
  PRT_CHECK(triangle < mesh.triangles.size());
  const auto& t = mesh.triangles[triangle];
  for (std::uint32_t i : t) PRT_CHECK(i < mesh.positions.size());
  const float m = std::max({mesh.positions[t[0]].cwiseAbs().maxCoeff(),
                            mesh.positions[t[1]].cwiseAbs().maxCoeff(),
                            mesh.positions[t[2]].cwiseAbs().maxCoeff()});
  return Eigen::Vector3f::Constant(spawn_gamma(kSpawnErrorUlps) * m);
}

Eigen::Vector3f spawn_origin(const Eigen::Vector3f& p, const Eigen::Vector3f& n_g,
                             const Eigen::Vector3f& p_error, const Eigen::Vector3f& dir) {
  const float d = n_g.cwiseAbs().dot(p_error);
  Eigen::Vector3f offset = d * n_g;
  if (n_g.dot(dir) < 0.0f) offset = -offset;
  Eigen::Vector3f o = p + offset;
  // p + offset is rounded to nearest, possibly back towards the surface: one float further
  // out on every axis the offset moves keeps the origin at least offset away (pbrt-v4's rule).
  for (int i = 0; i < 3; ++i) {
    if (offset[i] > 0.0f)
      o[i] = std::nextafter(o[i], kInf);
    else if (offset[i] < 0.0f)
      o[i] = std::nextafter(o[i], -kInf);
  }
  return o;
}

}  // namespace prt

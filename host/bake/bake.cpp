#include "host/bake/bake.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numbers>

#include "host/bake/bake_share.h"
#include "host/bake/subsurface.h"
#include "host/cl/cl_runtime.h"
#include "host/core/error.h"
#include "host/core/parallel.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_scale.h"
#include "host/rays/ray_caster.h"
#include "host/core/sampling.h"
#include "host/core/sh.h"
#include "host/cl/transfer_kernels.h"

namespace prt {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Largest orders accepted: vectors are limited by the kernels' SH tables (prt_shared.h's
// PRT_MAX_SH_ORDER = 32); matrices by memory, N_r x N_l floats per vertex and channel
// (order 10: 10^4 floats = 40 KB per vertex, 1.4 GB for the 36k-vertex bunny per channel).
constexpr int kMaxVectorOrder = 32;
constexpr int kMaxMatrixOrder = 10;
constexpr int kMaxBounces = 16;
constexpr int kMaxRays = 1 << 24;
// The shared tables (y: S x N_l floats, z: S x N_r; one per ray count) are the part of a bake's
// memory that grows with the rays rather than the vertices, and each worker's device holds a
// copy: their sum is bounded by this, so --rays at its maximum is refused at high orders (at
// order 5, vectors, 2^24 rays need 1.7 GB of table) instead of exhausting memory.
constexpr double kMaxTableBytes = double(std::size_t{1} << 30);

bool is_glossy(const Material& m) { return m.kind != Material::Kind::Lambert; }

std::size_t worker_count(std::size_t devices) {
  const std::size_t cores = resolve_threads(0);
  return std::max(devices, cores);
}

// Whether the per-vertex sampling azimuth may turn the frame: for transfer vectors only.
// Matrices keep the mesh's frame. Their exit side is expressed in the sampling frame, so a
// per-vertex random turn would (a) orient an anisotropic lobe randomly per vertex and (b) make
// neighbouring vertices' matrices differ by a random rotation of the exit side, which destroys
// the spatial coherence CPCA relies on (docs/bake.md has the measurement).
bool twist_frames(const BakeOptions& o) { return o.kind == TransferKind::Diffuse; }

// Vertex v's frame: the mesh's (tangent, bitangent, normal) turned about the normal by the
// vertex's own azimuth, so that neighbours do not share one sampling pattern (not turned when
// `twist` is false, see twist_frames).
Frame vertex_frame(const Mesh& mesh, std::uint64_t seed, bool twist, std::size_t v) {
  const float a = twist ? vertex_azimuth(seed, static_cast<std::uint32_t>(v)) : 0.0f;
  const float c = std::cos(a), s = std::sin(a);
  Frame f;
  f.col(0) = c * mesh.tangents[v] + s * mesh.bitangents[v];
  f.col(1) = -s * mesh.tangents[v] + c * mesh.bitangents[v];
  f.col(2) = mesh.normals[v];
  return f;
}

std::vector<Frame> vertex_frames(const Mesh& mesh, std::uint64_t seed, bool twist) {
  std::vector<Frame> frames(mesh.positions.size());
  for (std::size_t v = 0; v < frames.size(); ++v) frames[v] = vertex_frame(mesh, seed, twist, v);
  return frames;
}

// Runs fn(w) for every worker w in [0, count), each on a thread of its own (core/parallel.h; the
// caller's is worker 0's), and rethrows the first exception.
template <class F>
void run_workers(std::size_t count, F&& fn) {
  parallel_for(
      count, [&](std::size_t w, unsigned) { fn(w); }, static_cast<unsigned>(count));
}

// Bounce passes hold a batch's closest hits (12 bytes per ray) per worker (the kernels read them
// in place on CPU devices, host/cl/transfer_kernels.h): batches of at most this many bytes of hits,
// where the direct pass's batch size would hold 13 MiB per worker for the bunny at 1024 rays
// (docs/bake.md, Memory); a batch of 170 vertices x 1024 rays still costs far more rays than a
// launch (docs/bake.md, "Kernel and ray timings").
constexpr std::size_t kBounceHitBytes = std::size_t{2} << 20;

std::size_t pick_bounce_batch(const BakeOptions& o, int rays, std::size_t batch) {
  if (o.batch_vertices > 0) return o.batch_vertices;
  const std::size_t by_memory =
      kBounceHitBytes / (sizeof(RayHit) * static_cast<std::size_t>(std::max(1, rays)));
  return std::max<std::size_t>(1, std::min(batch, by_memory));
}

// Direct-pass batches hold, per worker, the batch's transfer on the host and on the device
// (rows x cols floats a vertex): at most this many bytes of it, so that matrices (625 floats a
// vertex at 25 x 25) keep the per-worker buffers near 1 MiB each instead of 2.7 MiB at the
// balance-only size for the bunny (docs/bake.md, Memory).
constexpr std::size_t kBatchTransferBytes = std::size_t{1} << 20;

// Floats of one vertex's transfer in one channel: N_l for vectors, N_r x N_l for matrices.
std::size_t floats_per_vertex(const BakeOptions& o) {
  const std::size_t cols = static_cast<std::size_t>(sh::num_coeffs(o.order));
  if (o.kind == TransferKind::Diffuse) return cols;
  const int exit = o.kind == TransferKind::Exit && o.exit_order > 0 ? o.exit_order : o.order;
  return static_cast<std::size_t>(sh::num_coeffs(exit)) * cols;
}

std::size_t pick_batch(const BakeOptions& o, int rays, std::size_t vertices, std::size_t workers) {
  const std::size_t floats = floats_per_vertex(o);
  if (o.batch_vertices > 0) return o.batch_vertices;
  // Enough batches for the dynamic split to balance (>= 16 per worker), each large enough to
  // amortise a kernel launch (>= 64 vertices) and small enough that per-batch buffers stay
  // near 16M ray results and kBatchTransferBytes of transfer.
  const std::size_t by_balance = vertices / (16 * workers) + 1;
  const std::size_t by_transfer =
      std::max<std::size_t>(64, kBatchTransferBytes / (sizeof(float) * floats));
  const std::size_t by_memory =
      std::min(by_transfer, std::max<std::size_t>(1, (16u << 20) / std::max(1, rays)));
  const std::size_t b = std::clamp<std::size_t>(std::min(by_balance, by_memory), 64, 4096);
  return std::min(b, by_memory);
}

std::string options_json(const BakeOptions& o) {
  nlohmann::json j = {
      {"order", o.order},
      {"exit_order", o.exit_order},
      {"rays", o.rays},
      {"bounces", o.bounces},
      {"material", to_string(o.material)},
      {"albedo", {o.material.albedo.x(), o.material.albedo.y(), o.material.albedo.z()}},
      {"kind", to_string(o.kind)},
      {"shadows", o.shadows},
      {"projection", to_string(o.projection)},
      {"subdivide_to", o.subdivide_to},
      {"device", o.device},
      {"seed", o.seed},
      {"accumulate", to_string(o.accumulate)},
      {"up", std::string(1, o.up)}};
  if (o.irradiance) j["irradiance"] = true;
  if (!o.albedo_from.empty()) j["albedo_from"] = o.albedo_from;
  if (!o.vertex_rays.empty()) {
    const auto [lo, hi] = std::minmax_element(o.vertex_rays.begin(), o.vertex_rays.end());
    double sum = 0;
    for (int r : o.vertex_rays) sum += r;
    j["rays"] = *hi;
    j["vertex_rays"] = {
        {"min", *lo}, {"max", *hi}, {"mean", sum / static_cast<double>(o.vertex_rays.size())}};
  }
  return j.dump();
}

// Surfaces are one-sided for the bounces: a diffuse bounce ray that reaches a triangle from
// behind (d . n_geometric >= 0, n_geometric = (p1 - p0) x (p2 - p0), the winding's front, which
// the vertex normals follow; face_normal below) carries no
// light; such hits are marked as escaped (kNoHit), which the gather skips. On a closed, consistently oriented mesh almost no ray does this; on an open
// one (a teapot's body and lid seen from inside) the back faces would otherwise reflect their
// front side's light (docs/bake.md has the measurement on the teapot). The direct pass's
// visibility is separate and unaffected: a back face still blocks the sky. The glossy gather has
// its own rule, per hit vertex (host/cl/transfer_kernels.h glossy_gather). The reference
// integrator (host/bake/reference.h) applies this same geometric rule.
// (p1 - p0) x (p2 - p0) of triangle `prim`: its winding's front, unnormalised.
Eigen::Vector3f face_normal(const Mesh& mesh, std::uint32_t prim) {
  const auto& t = mesh.triangles[prim];
  const Eigen::Vector3f& p0 = mesh.positions[t[0]];
  const Eigen::Vector3f e1 = mesh.positions[t[1]] - p0, e2 = mesh.positions[t[2]] - p0;
  return e1.cross(e2);
}

// `frames`: the frames of the vertices whose S = dirs.size() hits each `hits` holds, in order.
void drop_back_facing_hits(const Mesh& mesh, const std::vector<Frame>& frames,
                           const std::vector<Eigen::Vector3f>& dirs, RayHit* hits) {
  const std::size_t S = dirs.size();
  for (std::size_t v = 0; v < frames.size(); ++v)
    for (std::size_t k = 0; k < S; ++k) {
      RayHit& h = hits[v * S + k];
      if (h.prim == RayHit::kNoHit) continue;
      const Eigen::Vector3f d = frames[v] * dirs[k];
      if (!(face_normal(mesh, h.prim).dot(d) < 0.0f)) h.prim = RayHit::kNoHit;
    }
}

// The shape of one bake's transfer: orders, matrix size and the albedo's channels.
struct Shape {
  bool vectors = false, incident = false;
  int exit_order = 0;  // 0 for vectors
  int cols = 0, rows = 0;
  int channels = 1;
  std::size_t per_vertex = 0;  // rows x cols floats, one channel
  // Per-channel factors of the direct term and of every bounce term.
  Eigen::Vector3f direct_scale, bounce_scale;
};

Shape shape_of(const BakeOptions& o, const Mesh& mesh) {
  Shape s;
  s.vectors = o.kind == TransferKind::Diffuse;
  s.incident = o.kind == TransferKind::Incident;
  s.exit_order = o.kind == TransferKind::Exit ? (o.exit_order > 0 ? o.exit_order : o.order)
                                              : (s.incident ? o.order : 0);
  s.cols = sh::num_coeffs(o.order);
  s.rows = s.vectors ? 1 : sh::num_coeffs(s.exit_order);
  s.per_vertex = static_cast<std::size_t>(s.rows) * s.cols;
  if (mesh.has_albedo()) {
    // Per-vertex albedo (host/bake/bake.h): unit factors here, the hit vertices' albedos scale
    // the bounces' source (BakeRun::bounce_passes); colour needs three channels only when it
    // is carried from vertex to vertex.
    const bool coloured = std::any_of(mesh.albedo.begin(), mesh.albedo.end(), [](const auto& a) {
      return a.x() != a.y() || a.y() != a.z();
    });
    s.channels = coloured && o.bounces > 0 ? 3 : 1;
    s.direct_scale.setOnes();
    s.bounce_scale.setOnes();
    return s;
  }
  const Eigen::Vector3f albedo = o.material.albedo;
  // Incident transfer carries no BRDF of its own vertex (it is applied at render time), so its
  // direct term has no albedo; its bounce terms do (light reflected by the other vertices), so
  // with bounces and a coloured albedo it has three channels too.
  const bool unit_direct = s.incident || (s.vectors && o.irradiance);
  const bool grey =
      (unit_direct && o.bounces == 0) || (albedo.x() == albedo.y() && albedo.y() == albedo.z());
  s.channels = grey ? 1 : 3;
  s.direct_scale = unit_direct ? Eigen::Vector3f::Ones() : albedo;
  s.bounce_scale = albedo;
  if (grey) {
    s.direct_scale.setConstant(s.direct_scale.x());
    s.bounce_scale.setConstant(s.bounce_scale.x());
  }
  return s;
}

// One ray count's vertices: a contiguous range of the (permuted) mesh and its shared tables.
struct Level {
  int rays = 0;
  std::size_t begin = 0, end = 0;  // permuted vertex range
  ProjectionTables tables;
  std::vector<Eigen::Vector3f> dirs;
};

// Ray levels (adaptive sampling, BakeOptions::vertex_rays): vertices are baked in groups of
// equal ray count, each group a contiguous range of a permuted copy of the mesh (ordered by
// count, then index) so every kernel call keeps its contiguous vertex ranges; the result is put
// back in the mesh's order at the end. One count for all: no copy, no permutation.
struct Levels {
  std::vector<Level> levels;
  std::vector<std::uint32_t> order;  // adaptive: permuted position i holds mesh vertex order[i]
  Mesh permuted;  // adaptive: positions, normals and triangles in that order (what passes read)
  bool adaptive() const { return !order.empty(); }
};

Levels make_levels(const Mesh& mesh, const BakeOptions& o) {
  const std::size_t V = mesh.positions.size();
  Levels L;
  if (o.vertex_rays.empty()) {
    L.levels.emplace_back();
    L.levels.back().rays = o.rays;
    L.levels.back().end = V;
    return L;
  }
  const std::vector<int>& r = o.vertex_rays;
  L.order.resize(V);
  for (std::size_t v = 0; v < V; ++v) L.order[v] = static_cast<std::uint32_t>(v);
  std::stable_sort(L.order.begin(), L.order.end(),
                   [&](std::uint32_t a, std::uint32_t b) { return r[a] < r[b]; });
  std::vector<Level>& levels = L.levels;
  for (std::size_t i = 0; i < V; ++i) {
    if (levels.empty() || levels.back().rays != r[L.order[i]]) {
      if (!levels.empty()) levels.back().end = i;
      levels.emplace_back();
      levels.back().rays = r[L.order[i]];
      levels.back().begin = i;
    }
  }
  levels.back().end = V;
  std::vector<std::uint32_t> where(V);
  for (std::size_t i = 0; i < V; ++i) where[L.order[i]] = static_cast<std::uint32_t>(i);
  L.permuted.positions.reserve(V + 1);  // Embree's padding (RayCasterOptions::share_vertices)
  L.permuted.positions.resize(V);
  L.permuted.normals.resize(V);
  L.permuted.albedo.resize(mesh.albedo.size());
  for (std::size_t i = 0; i < V; ++i) {
    L.permuted.positions[i] = mesh.positions[L.order[i]];
    L.permuted.normals[i] = mesh.normals[L.order[i]];
    if (mesh.has_albedo()) L.permuted.albedo[i] = mesh.albedo[L.order[i]];
  }
  L.permuted.triangles = mesh.triangles;
  for (auto& t : L.permuted.triangles)
    for (int k = 0; k < 3; ++k) t[k] = where[t[k]];
  return L;
}

// Each level's sample directions and shared projection tables (host/bake/bake.h).
void fill_tables(std::vector<Level>& levels, const BakeOptions& o, const Shape& s) {
  Eigen::MatrixXd C;
  if (o.kind == TransferKind::Exit)
    C = local_operator(o.material, s.exit_order, o.order, o.projection);
  const int cols = s.cols, rows = s.rows;
  for (Level& level : levels) {
    const int S = level.rays;
    ProjectionTables& tables = level.tables;
    tables.samples = S;
    tables.cols = cols;
    tables.rows = s.vectors ? 0 : rows;
    level.dirs =
        s.vectors ? cosine_hemisphere_samples(S, o.seed) : uniform_hemisphere_samples(S, o.seed);
    tables.y.resize(static_cast<std::size_t>(S) * cols);
    if (!s.vectors) tables.z.resize(static_cast<std::size_t>(S) * rows);
    const double w = s.vectors ? 1.0 / S : 2.0 * std::numbers::pi / S;
    std::vector<double> ys(cols);
    for (int k = 0; k < S; ++k) {
      sh::evaluate(o.order, level.dirs[k].cast<double>().normalized(), ys.data());
      for (int j = 0; j < cols; ++j)
        tables.y[static_cast<std::size_t>(k) * cols + j] =
            static_cast<float>(s.vectors ? ys[j] * w : ys[j]);
      if (o.kind == TransferKind::Exit) {
        const Eigen::VectorXd zk = w * (C * Eigen::Map<const Eigen::VectorXd>(ys.data(), cols));
        for (int i = 0; i < rows; ++i)
          tables.z[static_cast<std::size_t>(k) * rows + i] = static_cast<float>(zk[i]);
      } else if (o.kind == TransferKind::Incident) {
        for (int i = 0; i < rows; ++i)
          tables.z[static_cast<std::size_t>(k) * rows + i] = static_cast<float>(w * ys[i]);
      }
    }
  }
}

// The frames the passes see, made a batch at a time rather than held for every vertex: from
// the mesh's own vertex indices (the azimuth hashes the index), in the order the passes see the
// vertices (adaptive levels: pass position i is mesh vertex order[i]).
struct PassFrames {
  const Mesh& mesh;  // in its own order, with its frames
  std::uint64_t seed = 0;
  bool twist = false;
  const std::vector<std::uint32_t>& order;  // empty: the mesh's order

  // The frames of pass positions [begin, end), into `out` (resized to end - begin).
  void fill(std::size_t begin, std::size_t end, std::vector<Frame>& out) const {
    out.resize(end - begin);
    for (std::size_t i = begin; i < end; ++i)
      out[i - begin] = vertex_frame(mesh, seed, twist, order.empty() ? i : order[i]);
  }
};

// Row-major 3 x 3 rotations of `frames`, as the kernels read them, into `out`.
void frame_rotations(const std::vector<Frame>& frames, float* out) {
  for (std::size_t v = 0; v < frames.size(); ++v)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) out[9 * v + 3 * r + c] = frames[v](r, c);
}

// Every frame's rotation (V of them) when a glossy gather reads the hit vertices' frames
// (bounces on matrices); else none: each batch makes its own.
std::vector<float> gather_rotations(const PassFrames& frames, std::size_t V,
                                    const BakeOptions& o) {
  if (o.kind == TransferKind::Diffuse || o.bounces == 0) return {};
  constexpr std::size_t kChunk = 4096;  // frames made at a time
  std::vector<float> rotations(9 * V);
  std::vector<Frame> chunk;
  for (std::size_t b = 0; b < V; b += kChunk) {
    frames.fill(b, std::min(V, b + kChunk), chunk);
    frame_rotations(chunk, rotations.data() + 9 * b);
  }
  return rotations;
}

// The albedo's direct factors (Shape::direct_scale) on n vertices' one-channel direct transfer
// `unit`, into `out` in the output's layout (n x channels x per_vertex); with one channel `out`
// may be `unit` (scaled in place).
void direct_albedo(const Shape& s, const float* unit, std::size_t n, float* out) {
  const std::size_t per_vertex = s.per_vertex;
  if (s.channels == 1) {
    const float a = s.direct_scale.x();
    if (a != 1.0f)
      for (std::size_t i = 0; i < n * per_vertex; ++i) out[i] = unit[i] * a;
    else if (out != unit)
      std::copy_n(unit, n * per_vertex, out);
    return;
  }
  for (std::size_t v = 0; v < n; ++v)
    for (int c = 0; c < s.channels; ++c) {
      const float* src = unit + v * per_vertex;
      float* dst = out + (v * s.channels + c) * per_vertex;
      for (std::size_t i = 0; i < per_vertex; ++i) dst[i] = s.direct_scale[c] * src[i];
    }
}

// No NaN or infinity leaves the bake: every input is validated and every kernel maps finite
// inputs to finite outputs, so a non-finite value here is a bug, reported with where it is
// rather than passed on to a file or the renderer. `x`: n values of the output from vertex
// `first_vertex` on, `width` values a vertex.
void check_finite(const float* x, std::size_t n, std::size_t width, std::size_t first_vertex) {
  const float* end = x + n;
  const float* bad = std::find_if(x, end, [](float y) { return !std::isfinite(y); });
  if (bad == end) return;
  const std::size_t at = static_cast<std::size_t>(bad - x);
  const std::size_t count =
      static_cast<std::size_t>(std::count_if(x, end, [](float y) { return !std::isfinite(y); }));
  throw InternalError("bake: " + std::to_string(count) + " of " + std::to_string(n) +
                      " transfer values are NaN or infinite (the first at vertex " +
                      std::to_string(first_vertex + at / width) + ")");
}

// A worker: one device (several workers may share one), its kernels and batch buffers.
struct Worker {
  std::unique_ptr<cl::Device> device;
  std::vector<std::unique_ptr<TransferKernels>> kernels;  // one per level
  std::vector<std::uint8_t> visible;
  std::vector<RayHit> hits;
  std::vector<float> out;
  std::vector<float> final;      // streamed bakes: the batch's output as the file stores it
  std::vector<float> rotations;  // the batch's frames, as the kernels read them
  // The batch's vertices as its rays leave them: frames, positions, normals, spawn errors.
  std::vector<Frame> frames;
  std::vector<Eigen::Vector3f> positions, normals, errors;
  double ray_s = 0, integrate_s = 0;
  std::size_t batches = 0, vertices = 0;
  std::uint64_t rays = 0;
};

// One bake's state between its passes: the mesh the passes see, its levels and frames, the
// workers, and the progress count.
class BakeRun {
 public:
  // Embree reads `work`'s triangles in place, and its positions when their capacity allows
  // (RayCasterOptions::share_vertices).
  BakeRun(const BakeOptions& o, const Shape& s, const Mesh& work, const std::vector<Level>& levels,
          const PassFrames& frames, const BakeProgress& progress, BakeShare& share)
      : o_(o),
        s_(s),
        work_(work),
        levels_(levels),
        frames_(frames),
        rotations_(gather_rotations(frames, work.positions.size(), o)),
        V_(work.positions.size()),
        progress_(progress),
        share_(share) {
    if (o.shadows || o.bounces > 0) {
      RayCasterOptions ro;
      ro.share_triangles = true;  // `work` outlives the run
      ro.share_vertices = true;
      ro.vertex_errors = false;  // errors_ instead, a third of the size
      caster_ = std::make_unique<RayCaster>(work, ro);
      errors_ = vertex_spawn_error_bounds(work);
    }
    chosen_ = cl::select_devices(o.device);
    W_ = worker_count(chosen_.size());
    workers_.resize(W_);
    run_workers(W_, [&](std::size_t wi) {  // devices and kernel builds in parallel
      workers_[wi].device = std::make_unique<cl::Device>(chosen_[wi % chosen_.size()]);
      for (const Level& level : levels_)
        workers_[wi].kernels.push_back(
            std::make_unique<TransferKernels>(*workers_[wi].device, level.tables, o.accumulate));
    });
  }

  // Pass 0: the direct transfer with unit albedo, one channel, into `unit` (V x per_vertex);
  // with a sink and no bounces, the output (the albedo applied) goes to the sink batch by
  // batch instead and `unit` stays empty.
  void direct_pass(std::vector<float>& unit, BakeStreamWriter* sink);
  // Every bounce (host/bake/bake.h), added into `transfer` (V x channels x per_vertex); with a
  // sink, the last bounce's sums go to it batch by batch and `transfer` is left as it was.
  void bounce_passes(std::vector<float>& transfer, BakeStreamWriter* sink);
  void fill_stats(BakeStats& stats) const;

 private:
  const std::vector<float>& times_albedo(const std::vector<float>& t,
                                         std::vector<float>& out) const;
  // The worker's batch [b, e) as its rays leave it (Worker::frames, and with rays cast
  // Worker::positions, normals, errors).
  void batch_vertices(Worker& wk, std::size_t b, std::size_t e) const;
  void report(std::size_t n, int pass) {
    const std::size_t d = done_.fetch_add(n) + n;
    if (!progress_) return;
    std::lock_guard<std::mutex> lock(progress_mutex_);
    progress_(share_.progress(d), V_, pass, 1 + o_.bounces, rays_total_.load());
  }
  // Where one bounce's batches go: added into `dst` (V x width), or, with a sink, added to
  // `base` (the sum of the earlier passes) batch by batch and put to the sink. `into_zeros`:
  // the bounce is summed on its own first (a separate array of zeros), then added to `base`,
  // the order of the unstreamed bake's additions.
  struct BounceTarget {
    float* dst = nullptr;
    const float* base = nullptr;
    BakeStreamWriter* sink = nullptr;
    bool into_zeros = false;
  };
  // One bounce over one level: gathers `src` at the hits into `target`.
  void gather_level(std::size_t li, const std::vector<float>& src, const BounceTarget& target,
                    const std::uint32_t* tri_flat, const std::vector<float>& dirs_flat,
                    const std::vector<float>& view_op, int bounce);

  const BakeOptions& o_;
  const Shape& s_;
  const Mesh& work_;
  const std::vector<Level>& levels_;
  const PassFrames& frames_;
  const std::vector<float> rotations_;  // gather_rotations
  std::vector<float> errors_;           // vertex_spawn_error_bounds of work_, when rays are cast
  const std::size_t V_;
  const BakeProgress& progress_;
  BakeShare& share_;  // where the batches come from, how passes are exchanged
  std::unique_ptr<RayCaster> caster_;
  std::vector<cl::DeviceInfo> chosen_;
  std::size_t W_ = 0;
  std::vector<Worker> workers_;
  std::mutex progress_mutex_;
  std::atomic<std::uint64_t> rays_total_{0};
  std::atomic<std::size_t> done_{0};
};

void BakeRun::batch_vertices(Worker& wk, std::size_t b, std::size_t e) const {
  frames_.fill(b, e, wk.frames);
  if (!caster_) return;
  const auto first = static_cast<std::ptrdiff_t>(b), last = static_cast<std::ptrdiff_t>(e);
  wk.positions.assign(work_.positions.begin() + first, work_.positions.begin() + last);
  wk.normals.assign(work_.normals.begin() + first, work_.normals.begin() + last);
  wk.errors.resize(e - b);
  for (std::size_t v = b; v < e; ++v) wk.errors[v - b].setConstant(errors_[v]);
}

void BakeRun::direct_pass(std::vector<float>& unit, BakeStreamWriter* sink) {
  const std::size_t per_vertex = s_.per_vertex;
  const bool stream = sink && o_.bounces == 0;
  if (!stream) unit.assign(V_ * per_vertex, 0.0f);
  for (std::size_t li = 0; li < levels_.size(); ++li) {
    const Level& level = levels_[li];
    const int S = level.rays;
    share_.start(level.begin, level.end, pick_batch(o_, S, V_, share_.workers(W_)));
    run_workers(W_, [&](std::size_t wi) {
      Worker& wk = workers_[wi];
      std::size_t b, e;
      while (share_.next(&b, &e)) {
        const std::size_t n = e - b;
        wk.visible.resize(n * S);
        auto t0 = Clock::now();
        batch_vertices(wk, b, e);
        if (o_.shadows) {
          caster_->vertex_visibility(wk.positions, wk.normals, wk.errors, wk.frames, 0, n,
                                     level.dirs, wk.visible.data());
          wk.rays += n * S;
          rays_total_ += n * S;
        } else {
          std::fill(wk.visible.begin(), wk.visible.end(), std::uint8_t{1});
        }
        wk.ray_s += since(t0);
        t0 = Clock::now();
        if (stream) wk.out.resize(n * per_vertex);
        float* dst = stream ? wk.out.data() : unit.data() + b * per_vertex;
        wk.kernels[li]->project_visibility(wk.visible.data(), n, dst);
        const float* rotations = nullptr;
        if (rotations_.empty()) {
          wk.rotations.resize(9 * n);
          frame_rotations(wk.frames, wk.rotations.data());
          rotations = wk.rotations.data();
        } else {
          rotations = rotations_.data() + 9 * b;
        }
        wk.kernels[li]->rotate_sh(o_.order, rotations, n, s_.rows, dst);
        wk.integrate_s += since(t0);
        if (stream) {
          const std::size_t width = static_cast<std::size_t>(s_.channels) * per_vertex;
          float* out = dst;
          if (s_.channels != 1) {
            wk.final.resize(n * width);
            out = wk.final.data();
          }
          direct_albedo(s_, dst, n, out);
          check_finite(out, n * width, width, b);
          sink->put(b, n, out);
        }
        wk.batches++;
        wk.vertices += n;
        report(n, 0);
      }
      // The direct pass's batch buffers are not needed by the bounces.
      wk.kernels[li]->release_buffers();
      std::vector<std::uint8_t>().swap(wk.visible);
      std::vector<float>().swap(wk.out);
      std::vector<float>().swap(wk.final);
      std::vector<float>().swap(wk.rotations);
    });
  }
  if (!stream)
    share_.exchange(unit.data(), per_vertex, o_.bounces > 0);  // the bounces read every vertex
}

void BakeRun::gather_level(std::size_t li, const std::vector<float>& src,
                           const BounceTarget& target, const std::uint32_t* tri_flat,
                           const std::vector<float>& dirs_flat, const std::vector<float>& view_op,
                           int bounce) {
  const Level& level = levels_[li];
  const int S = level.rays;
  const bool vectors = s_.vectors;
  const int channels = s_.channels;
  const std::size_t per_vertex = s_.per_vertex;
  const std::size_t width = static_cast<std::size_t>(channels) * per_vertex;  // per vertex
  share_.start(level.begin, level.end,
               pick_bounce_batch(o_, S, pick_batch(o_, S, V_, share_.workers(W_))));
  run_workers(W_, [&](std::size_t wi) {
    Worker& wk = workers_[wi];
    TransferKernels& kernels = *wk.kernels[li];
    auto t0 = Clock::now();
    if (vectors) {
      kernels.set_gather_source(tri_flat, work_.triangles.size(), src.data(), V_,
                                static_cast<int>(width));
    } else {
      GlossySource gs;
      gs.frames = rotations_.data();
      gs.triangles = tri_flat;
      gs.triangle_count = work_.triangles.size();
      gs.directions = dirs_flat.data();
      gs.source = src.data();
      gs.vertex_count = V_;
      gs.channels = channels;
      gs.source_rows = s_.rows;
      gs.view_order = s_.incident ? o_.order : s_.exit_order;
      gs.view_operator = s_.incident ? view_op.data() : nullptr;
      kernels.set_glossy_source(gs);
    }
    wk.integrate_s += since(t0);
    std::size_t b, e;
    while (share_.next(&b, &e)) {
      const std::size_t n = e - b;
      wk.hits.resize(n * S);
      t0 = Clock::now();
      batch_vertices(wk, b, e);
      caster_->vertex_hits(wk.positions, wk.normals, wk.errors, wk.frames, 0, n, level.dirs,
                           wk.hits.data());
      if (vectors) drop_back_facing_hits(work_, wk.frames, level.dirs, wk.hits.data());
      wk.rays += n * S;
      rays_total_ += n * S;
      wk.ray_s += since(t0);
      t0 = Clock::now();
      wk.out.resize(n * width);
      if (vectors)
        kernels.gather_hits(wk.hits.data(), n, S, 1.0f / static_cast<float>(S), wk.out.data());
      else
        kernels.glossy_gather(wk.hits.data(), b, n, wk.out.data());
      wk.integrate_s += since(t0);
      float* batch_dst = nullptr;
      if (!target.sink) {
        batch_dst = target.dst + b * width;
      } else {  // the batch alone, from zeros or from the earlier passes' sum
        wk.final.resize(n * width);
        batch_dst = wk.final.data();
        if (target.into_zeros)
          std::fill(wk.final.begin(), wk.final.end(), 0.0f);
        else
          std::copy_n(target.base + b * width, n * width, batch_dst);
      }
      for (std::size_t v = 0; v < n; ++v)
        for (int c = 0; c < channels; ++c) {
          const float a = s_.bounce_scale[c];
          const std::size_t at = v * width + static_cast<std::size_t>(c) * per_vertex;
          const float* in = wk.out.data() + at;
          float* row = batch_dst + at;
          for (std::size_t j = 0; j < per_vertex; ++j) row[j] += a * in[j];
        }
      if (target.sink) {
        if (target.into_zeros)
          for (std::size_t i = 0; i < n * width; ++i) batch_dst[i] += target.base[b * width + i];
        check_finite(batch_dst, n * width, width, b);
        target.sink->put(b, n, batch_dst);
      }
      wk.batches++;
      report(n, bounce);
    }
    if (!vectors) kernels.clear_glossy_source();
    std::vector<float>().swap(wk.final);
  });
}

// Bounces: gather the previous bounce at the hit points (host/bake/bake.h), diffuse with
// gather_hits, glossy with glossy_gather. Memory: bounce 1 reads the output (the direct
// transfer) and writes a full copy; the last bounce (b >= 2) reads the previous one and adds
// straight into the output; bounces in between hold three arrays. So up to two bounces peak at
// twice the output. The devices read the previous bounce, the mesh and the hits in place where
// they share host memory (host/cl/transfer_kernels.h), and the batches are smaller than the
// direct pass's (pick_bounce_batch) so the closest hits stay small. Each level gathers its own
// vertex range with its own directions, from the previous bounce of every vertex.
void BakeRun::bounce_passes(std::vector<float>& transfer, BakeStreamWriter* sink) {
  if (o_.bounces == 0) return;
  std::vector<float> prev, cur;
  const int cols = s_.cols;
  const std::uint32_t* tri_flat = work_.triangle_indices();
  // Glossy: the sample directions, and for incident matrices the view operator C (the local
  // BRDF operator at N_l x N_l, unit albedo): the hit vertex's exit radiance towards p is
  // y(v)^T C T_q l.
  std::vector<std::vector<float>> dirs_flat(levels_.size());
  std::vector<float> view_op;
  if (!s_.vectors) {
    for (std::size_t li = 0; li < levels_.size(); ++li) {
      const std::vector<Eigen::Vector3f>& d = levels_[li].dirs;
      dirs_flat[li].resize(3 * d.size());
      for (std::size_t k = 0; k < d.size(); ++k)
        for (int i = 0; i < 3; ++i) dirs_flat[li][3 * k + static_cast<std::size_t>(i)] = d[k][i];
    }
    if (s_.incident) {
      const Eigen::MatrixXd Ci = local_operator(o_.material, o_.order, o_.order, o_.projection);
      view_op.resize(static_cast<std::size_t>(cols) * static_cast<std::size_t>(cols));
      for (int a = 0; a < cols; ++a)
        for (int j = 0; j < cols; ++j)
          view_op[static_cast<std::size_t>(a) * static_cast<std::size_t>(cols) +
                  static_cast<std::size_t>(j)] = static_cast<float>(Ci(a, j));
    }
  }
  std::vector<float> lit;  // per-vertex albedo: the previous bounce times each vertex's albedo
  for (int bounce = 1; bounce <= o_.bounces; ++bounce) {
    const std::vector<float>& unlit = bounce == 1 ? transfer : prev;
    const std::vector<float>& src = work_.has_albedo() ? times_albedo(unlit, lit) : unlit;
    const bool add_direct = bounce > 1 && bounce == o_.bounces;
    done_ = 0;
    if (sink && bounce == o_.bounces) {  // the last bounce's sums go to the file
      BounceTarget target;
      target.base = transfer.data();
      target.sink = sink;
      target.into_zeros = !add_direct;
      for (std::size_t li = 0; li < levels_.size(); ++li)
        gather_level(li, src, target, tri_flat, dirs_flat[li], view_op, bounce);
      return;
    }
    if (!add_direct) cur.assign(transfer.size(), 0.0f);
    float* dst = add_direct ? transfer.data() : cur.data();
    BounceTarget target;
    target.dst = dst;
    for (std::size_t li = 0; li < levels_.size(); ++li)
      gather_level(li, src, target, tri_flat, dirs_flat[li], view_op, bounce);
    // The next bounce reads every vertex of this one; after the last only the writer needs it.
    share_.exchange(dst, static_cast<std::size_t>(s_.channels) * s_.per_vertex,
                    bounce < o_.bounces);
    if (!add_direct) {
      for (std::size_t i = 0; i < transfer.size(); ++i) transfer[i] += cur[i];
      prev.swap(cur);
    }
  }
}

// The radiance leaving each vertex per unit lighting, alpha_q t_q (host/bake/bake.h: per-vertex
// albedo), into `out`: channel c of a three-channel transfer times alpha_q's component c, one
// channel (every albedo grey, or no bounce carries colour) times its first.
const std::vector<float>& BakeRun::times_albedo(const std::vector<float>& t,
                                                std::vector<float>& out) const {
  const std::size_t per_vertex = s_.per_vertex;
  const int channels = s_.channels;
  out.resize(t.size());
  for (std::size_t v = 0; v < V_; ++v)
    for (int c = 0; c < channels; ++c) {
      const float a = work_.albedo[v][c];
      const std::size_t at =
          (v * static_cast<std::size_t>(channels) + static_cast<std::size_t>(c)) * per_vertex;
      for (std::size_t j = 0; j < per_vertex; ++j) out[at + j] = a * t[at + j];
    }
  return out;
}

void BakeRun::fill_stats(BakeStats& stats) const {
  stats.vertices = V_;
  for (const Level& level : levels_) stats.levels.push_back({level.rays, level.end - level.begin});
  stats.rays = rays_total_.load();
  for (std::size_t d = 0; d < chosen_.size(); ++d) {
    BakeDeviceStats ds;
    ds.name = chosen_[d].name;
    for (std::size_t wi = d; wi < W_; wi += chosen_.size()) {
      ds.batches += workers_[wi].batches;
      ds.vertices += workers_[wi].vertices;
      ds.integrate_seconds += workers_[wi].integrate_s;
    }
    stats.devices.push_back(ds);
  }
  for (const auto& wk : workers_) {
    stats.ray_seconds += wk.ray_s;
    stats.integrate_seconds += wk.integrate_s;
  }
}

// The albedo scales each channel of the direct transfer `unit` (one channel) into `transfer`;
// with one channel they are the same array, scaled in place.
void apply_direct_albedo(const Shape& s, std::size_t V, std::vector<float>& unit_rgb,
                         std::vector<float>& transfer) {
  if (s.channels == 1) {
    direct_albedo(s, transfer.data(), V, transfer.data());
    return;
  }
  transfer.assign(V * s.channels * s.per_vertex, 0.0f);
  direct_albedo(s, unit_rgb.data(), V, transfer.data());
  unit_rgb.clear();
  unit_rgb.shrink_to_fit();
}

// Back to the mesh's vertex order (adaptive levels only).
void restore_vertex_order(const std::vector<std::uint32_t>& order, std::size_t width,
                          std::vector<float>& transfer) {
  std::vector<float> ordered(transfer.size());
  for (std::size_t i = 0; i < order.size(); ++i)
    std::copy_n(transfer.data() + i * width, width, ordered.data() + order[i] * width);
  transfer.swap(ordered);
}

BakeHeader make_header(const Mesh& mesh, const BakeOptions& o, const Shape& s, int max_rays) {
  BakeHeader h;
  h.kind = o.kind;
  h.vertices = static_cast<std::uint32_t>(mesh.positions.size());
  h.triangles = static_cast<std::uint32_t>(mesh.triangles.size());
  h.channels = static_cast<std::uint32_t>(s.channels);
  h.light_order = static_cast<std::uint32_t>(o.order);
  // Only exit matrices have an exit side; incident matrices are N_l x N_l (host/io/bake_file.h).
  h.exit_order = static_cast<std::uint32_t>(o.kind == TransferKind::Exit ? s.exit_order : 0);
  h.rays = static_cast<std::uint32_t>(max_rays);  // the most any vertex got
  h.bounces = static_cast<std::uint32_t>(o.bounces);
  h.shadows = o.shadows;
  h.up = o.up;
  h.seed = o.seed;
  h.mesh_checksum = mesh_checksum(mesh);
  h.albedo = mesh.has_albedo();
  h.material = to_string(o.material);
  h.projection = to_string(o.projection);
  h.options_json = options_json(o);
  return h;
}

// A per-vertex albedo replaces the material's (host/bake/bake.h).
void check_vertex_albedo(const Mesh& mesh, const BakeOptions& o) {
  if (!mesh.has_albedo()) return;
  if (mesh.albedo.size() != mesh.positions.size())
    throw InputError("mesh", "the per-vertex albedo has " + std::to_string(mesh.albedo.size()) +
                                 " entries for " + std::to_string(mesh.positions.size()) +
                                 " vertices");
  for (std::size_t v = 0; v < mesh.albedo.size(); ++v)
    if (!mesh.albedo[v].allFinite() || mesh.albedo[v].minCoeff() < 0 ||
        mesh.albedo[v].maxCoeff() > 1)
      throw InputError("mesh", "the albedo of vertex " + std::to_string(v) +
                                   " is not finite or not in [0, 1]");
  if (o.material.albedo != Eigen::Vector3f::Ones())
    throw InputError::value("albedo", "the mesh has a per-vertex albedo, which replaces the "
                                      "material's: the material's albedo must be 1");
}

}  // namespace

void validate_bake_options(const BakeOptions& o) {
  const bool vectors = o.kind == TransferKind::Diffuse;
  const int max_order = vectors ? kMaxVectorOrder : kMaxMatrixOrder;
  if (o.order < 1 || o.order > max_order)
    throw InputError::value("order", "must be between 1 and " + std::to_string(max_order) +
                                         " for " + to_string(o.kind) + " transfer, got " +
                                         std::to_string(o.order));
  if (o.kind == TransferKind::Exit && (o.exit_order < 0 || o.exit_order > kMaxMatrixOrder))
    throw InputError::value("exit_order",
                            "must be between 1 and " + std::to_string(kMaxMatrixOrder) +
                                " (0: same as order), got " + std::to_string(o.exit_order));
  if (o.rays < 1 || o.rays > kMaxRays)
    throw InputError::value("rays", "must be between 1 and " + std::to_string(kMaxRays) + ", got " +
                                        std::to_string(o.rays));
  if (!o.vertex_rays.empty()) {
    std::vector<int> distinct;
    for (std::size_t v = 0; v < o.vertex_rays.size(); ++v) {
      const int r = o.vertex_rays[v];
      if (r < 1 || r > kMaxRays)
        throw InputError::value("vertex_rays", "vertex " + std::to_string(v) + " has " +
                                                   std::to_string(r) +
                                                   " rays; each count must be "
                                                   "between 1 and " +
                                                   std::to_string(kMaxRays));
      if (distinct.size() <= kMaxRayLevels &&
          std::find(distinct.begin(), distinct.end(), r) == distinct.end())
        distinct.push_back(r);
    }
    if (distinct.size() > kMaxRayLevels)
      throw InputError::value("vertex_rays", "more than " + std::to_string(kMaxRayLevels) +
                                                 " distinct ray counts (use powers of two)");
  }
  {
    const int exit = o.kind == TransferKind::Exit && o.exit_order > 0 ? o.exit_order : o.order;
    const double per_ray = sizeof(float) * double(sh::num_coeffs(o.order) +
                                                  (vectors ? 0 : sh::num_coeffs(exit)));
    std::vector<int> counts = o.vertex_rays.empty() ? std::vector<int>{o.rays} : o.vertex_rays;
    std::sort(counts.begin(), counts.end());
    counts.erase(std::unique(counts.begin(), counts.end()), counts.end());
    double bytes = 0;
    for (int r : counts) bytes += per_ray * r;
    if (bytes > kMaxTableBytes) {
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "%d rays need %.2g GB of sample tables at these orders (rays x %.0f "
                    "bytes), more than the %.2g GB allowed: at most %.0f rays per vertex",
                    counts.back(), bytes * 1e-9, per_ray, kMaxTableBytes * 1e-9,
                    std::floor(kMaxTableBytes / per_ray));
      throw InputError::value(o.vertex_rays.empty() ? "rays" : "vertex_rays", buf);
    }
  }
  if (o.bounces < 0 || o.bounces > kMaxBounces)
    throw InputError::value("bounces", "must be between 0 and " + std::to_string(kMaxBounces) +
                                           ", got " + std::to_string(o.bounces));
  if (o.material.medium) {
    validate_medium(*o.material.medium);
    check_subsurface_kind(o);
  }
  if (vectors && is_glossy(o.material))
    throw InputError::value("kind",
                            "diffuse transfer vectors need material lambert; a glossy "
                            "material needs kind exit or incident");
  for (int c = 0; c < 3; ++c)
    if (!std::isfinite(o.material.albedo[c]) || o.material.albedo[c] < 0 ||
        o.material.albedo[c] > 1)
      throw InputError::value("albedo", "each component must be in [0, 1]");
  if (!valid_up_axis(o.up))
    throw InputError::value("up", "'" + std::string(1, o.up) + "' is not one of x, y, z");
}

namespace {

// A subsurface material sets its own colour and is baked by one process.
void check_medium_bake(const Mesh& input, const BakeOptions& o, const BakeShare* share) {
  if (!o.material.medium) return;
  if (input.has_albedo())
    throw InputError::value("material", "a subsurface medium sets its own colour; a per-vertex "
                                        "albedo does not apply to it");
  if (share && share->processes() > 1)
    throw InputError::value("material",
                            "a subsurface material is baked by one process, not "
                            "shared between several (mpirun -n 1, or no mpirun)");
}

}  // namespace

BakeFile bake(const Mesh& input, const BakeOptions& o, BakeStats* stats,
              const BakeProgress& progress, BakeShare* share) {
  validate_bake_options(o);
  check_medium_bake(input, o, share);
  if (o.material.medium) return bake_subsurface(input, o, stats, progress);  // keeps its own copy
  return bake(Mesh(input), o, stats, progress, share);
}

namespace {

// bake(Mesh&&), and with `path` bake_to_file: the file written there, its transfer streamed
// when the bake is this process's alone with one ray count (host/bake/bake.h).
BakeFile bake_mesh(Mesh&& input, const BakeOptions& o, BakeStats* stats,
                   const BakeProgress& progress, BakeShare* share, const std::string* path) {
  validate_bake_options(o);
  check_medium_bake(input, o, share);
  if (o.material.medium) {
    BakeFile file = bake_subsurface(input, o, stats, progress);
    if (path) {
      write_bake(*path, file);
      std::vector<float>().swap(file.transfer);
    }
    return file;
  }
  const auto t_start = Clock::now();
  if (input.positions.empty() || input.triangles.empty())
    throw InputError("mesh", "nothing to bake: the mesh has no triangles");
  if (!o.vertex_rays.empty() && o.vertex_rays.size() != input.positions.size())
    throw InputError::value(
        "vertex_rays", "has " + std::to_string(o.vertex_rays.size()) + " counts for a mesh of " +
                           std::to_string(input.positions.size()) + " vertices");

  BakeFile file;
  file.mesh = std::move(input);
  // Room for the padding Embree reads after the last position, so that it shares them
  // (RayCasterOptions::share_vertices) rather than copying them.
  file.mesh.positions.reserve(file.mesh.positions.size() + 1);
  if (!file.mesh.has_frames()) compute_frames(file.mesh);
  const RangeScaledMesh scaled(file.mesh);  // the file keeps the input's positions
  const Mesh& mesh = scaled.mesh();
  const std::size_t V = mesh.positions.size();
  check_vertex_albedo(file.mesh, o);
  const Shape s = shape_of(o, file.mesh);
  Levels L = make_levels(mesh, o);
  fill_tables(L.levels, o, s);
  file.header = make_header(file.mesh, o, s, L.levels.back().rays);
  const PassFrames frames{mesh, o.seed, twist_frames(o), L.order};
  const Mesh& work = L.adaptive() ? L.permuted : mesh;  // the mesh the passes see
  LocalShare local;
  BakeRun run(o, s, work, L.levels, frames, progress, share ? *share : local);
  std::unique_ptr<BakeStreamWriter> sink;
  if (path && bake_streams(o, share)) sink = std::make_unique<BakeStreamWriter>(*path, file);
  const double setup_s = since(t_start);

  // The direct pass writes one channel, straight into the output when there is one channel;
  // with three it is expanded afterwards. Either way the peak is one channel's transfer plus
  // the output (host/bake/bake.h, memory).
  std::vector<float>& transfer = file.transfer;
  std::vector<float> unit_rgb;
  run.direct_pass(s.channels == 1 ? transfer : unit_rgb, sink.get());
  if (!sink || o.bounces > 0) apply_direct_albedo(s, V, unit_rgb, transfer);
  run.bounce_passes(transfer, sink.get());

  const std::size_t width = static_cast<std::size_t>(s.channels) * s.per_vertex;
  if (sink) {
    std::vector<float>().swap(transfer);
    sink->commit();
  } else {
    if (L.adaptive()) restore_vertex_order(L.order, width, transfer);
    check_finite(transfer.data(), transfer.size(), width, 0);
    if (path) {
      write_bake(*path, file);
      std::vector<float>().swap(transfer);
    }
  }
  if (stats) {
    *stats = {};
    run.fill_stats(*stats);
    stats->setup_seconds = setup_s;
    stats->seconds = since(t_start);
  }
  return file;
}

}  // namespace

BakeFile bake(Mesh&& input, const BakeOptions& o, BakeStats* stats, const BakeProgress& progress,
              BakeShare* share) {
  return bake_mesh(std::move(input), o, stats, progress, share, nullptr);
}

BakeFile bake_to_file(Mesh&& mesh, const std::string& path, const BakeOptions& o, BakeStats* stats,
                      const BakeProgress& progress, BakeShare* share) {
  return bake_mesh(std::move(mesh), o, stats, progress, share, &path);
}

bool bake_streams(const BakeOptions& o, const BakeShare* share) {
  return !share && o.vertex_rays.empty() && !o.material.medium;
}

int bake_channels(const BakeOptions& o, const Mesh& mesh) { return shape_of(o, mesh).channels; }

double bare_ray_loop(const Mesh& input, const BakeOptions& o, std::uint64_t* rays) {
  Mesh mesh = scale_by_power_of_two(input, range_exponent(input));
  if (!mesh.has_frames()) compute_frames(mesh);
  const std::size_t V = mesh.positions.size();
  const bool vectors = o.kind == TransferKind::Diffuse;
  const std::vector<Eigen::Vector3f> local_dirs = vectors
                                                      ? cosine_hemisphere_samples(o.rays, o.seed)
                                                      : uniform_hemisphere_samples(o.rays, o.seed);
  const std::vector<Frame> frames = vertex_frames(mesh, o.seed, twist_frames(o));
  RayCaster caster(mesh);
  const std::size_t W = worker_count(cl::select_devices(o.device).size());
  const std::size_t batch = pick_batch(o, o.rays, V, W);
  LocalShare queue;
  queue.start(0, V, batch);
  const auto t0 = Clock::now();
  run_workers(W, [&](std::size_t) {
    std::vector<std::uint8_t> visible;
    std::size_t b, e;
    while (queue.next(&b, &e)) {
      visible.resize((e - b) * o.rays);
      caster.vertex_visibility(mesh.positions, mesh.normals, caster.vertex_errors(), frames, b, e,
                               local_dirs, visible.data());
    }
  });
  if (rays) *rays = static_cast<std::uint64_t>(V) * o.rays;
  return since(t0);
}

}  // namespace prt

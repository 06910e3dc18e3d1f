#include "host/io/cpca_file.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <span>
#include <utility>

#include "host/cpca/coherence.h"
#include "host/io/atomic_file.h"
#include "host/io/binary_format.h"
#include "host/core/error.h"
#include "host/io/npy.h"

// Note: this file does not call into host/cpca/cpca.cpp (reconstruct, to_string(Method)): the
// reconstruction x~_p = x_0 + sum_i w_p^i x_i is computed inline from the Model fields, and the
// method is stored as its enum value. Only the types of host/cpca/cpca.h are used, and
// cpca::overdraw (host/cpca/coherence.h) for the overdraw before coherence.

namespace prt {

using namespace binfmt;

// The float64 header fields are stored as their IEEE 754 bit patterns.
static_assert(sizeof(double) == 8 && std::numeric_limits<double>::is_iec559);

namespace {

// ---- Layout (docs/file-formats.md has the table; the frame is host/io/binary_format.h's) --------

// Fixed fields of the header section: 3 uint64 (payload size, mesh checksum, seed), 4 float64
// (squared error, data squared norm, relative error, seconds), 19 uint32 (kind, vertices,
// triangles, channels, light order, exit order, rows, cols, dims, rays, bounces, shadows, method,
// adaptive, clusters, max_pca, iterations, has_reference, up), in version 3 2 uint32
// (superclusters, max clusters per draw) and 3 float64 (coherence, error and overdraw before
// coherence), in version 4 1 uint32 (albedo), then four uint32 string lengths. Version 3 has no
// albedo field, version 2 neither the supercluster nor the coherence fields, version 1 not the up
// field either (18 uint32).
constexpr std::size_t kFixedHeaderBytes = 3 * 8 + 4 * 8 + 19 * 4 + 2 * 4 + 3 * 8 + 4;
constexpr std::size_t kFixedHeaderBytesV1 = 3 * 8 + 4 * 8 + 18 * 4;
constexpr std::uint32_t kFirstVersionWithSuperclusters = 3;
constexpr std::size_t kStringCount = 4;
constexpr std::uint32_t kMethodCount = 3;  // cpca::Method: 0 vq, 1 static, 2 iterative

static_assert(kCpcaMagicBytes == kMagicBytes && kBakeMagicBytes == kMagicBytes);
constexpr Format kFormat{".cpca",
                         ".cpca file",
                         kCpcaMagic,
                         kCpcaVersion,
                         kOldestCpcaVersion,
                         min_header_bytes(kFixedHeaderBytesV1, kStringCount),
                         max_header_bytes(kFixedHeaderBytes, kStringCount),
                         kBakeMagic,
                         "not a .cpca file: it is a .prtb bake file (it starts \"PRTBAKE\\0\"; "
                         "prt compress makes a .cpca file of it)"};

const char* method_name(std::uint32_t m) {
  switch (m) {
    case 0: return "vq";
    case 1: return "static";
    case 2: return "iterative";
    default: return "unknown";
  }
}

// Shortest text that reads back as the same double ("nan", "inf" for those).
std::string number_text(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}
std::string number_text(float v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

// ---- Sizes ------------------------------------------------------------------------------------

// Checked uint64 arithmetic: `ok` turns false on overflow (a corrupted count).
struct Checked {
  std::uint64_t v = 0;
  bool ok = true;
  Checked& add(std::uint64_t x) {
    ok = ok && !__builtin_add_overflow(v, x, &v);
    return *this;
  }
  static Checked product(std::initializer_list<std::uint64_t> xs) {
    Checked c;
    c.v = 1;
    for (std::uint64_t x : xs) c.ok = c.ok && !__builtin_mul_overflow(c.v, x, &c.v);
    return c;
  }
};

// The element counts of every payload array, from the header.
struct Counts {
  std::uint64_t v = 0, t = 0, k = 0, m = 0, d = 0;
  bool reference = false, superclusters = false, albedo = false;
  std::uint64_t means() const { return k * d; }
  std::uint64_t basis() const { return k * m * d; }
  std::uint64_t weights() const { return v * m; }
  std::uint64_t reference_values() const { return reference ? v * d : 0; }
};

Counts counts_of(const CpcaHeader& h) {
  return {h.vertices, h.triangles,     h.clusters,         h.max_pca,
          h.dims(),   h.has_reference, h.superclusters > 0, h.albedo};
}

// Payload bytes: 48 V (mesh) + 12 T + 4 K D (means) + 4 K M D (basis) + 4 V (ids) + 4 V M
// (weights) + 4 K (n') + 4 K (sizes) + 8 K (errors) + 4 V (vertex errors) + 4 V D (reference)
// + 4 K (supercluster ids, when S > 0) + 12 V (the per-vertex albedo, when stored).
// ok = false when that overflows 64 bits (only for a corrupted header: with K <= V < 2^32,
// M <= 64 and D < 2^26 it can exceed 2^64 only through the basis term).
Checked payload_bytes(const Counts& c) {
  Checked total;
  const std::uint64_t per_vertex = kMeshBytesPerVertex + 4 + 4;  // mesh, id, vertex error
  for (const Checked& part :
       {Checked::product({per_vertex, c.v}), Checked::product({kBytesPerTriangle, c.t}),
        Checked::product({4, c.k, c.d}), Checked::product({4, c.k, c.m, c.d}),
        Checked::product({4, c.v, c.m}), Checked::product({16, c.k}),
        Checked::product({4, c.v, c.d, c.reference ? 1u : 0u}),
        Checked::product({4, c.k, c.superclusters ? 1u : 0u}),
        Checked::product({kBytesPerVector, c.v, c.albedo ? 1u : 0u})}) {
    total.ok = total.ok && part.ok;
    total.add(part.v);
  }
  return total;
}

// The payload arrays after the mesh's five, in file order (docs/file-formats.md), for the writer
// (B = ConstBlock, F = const CpcaFile) and the reader (B = Block, F = CpcaFile). The model's
// n'_k travel as uint32 through pca_count (K' entries). Sizes from the header's counts c.
template <class B, class F>
void append_model_blocks(std::vector<B>& blocks, F& f, std::vector<std::uint32_t>& pca_count,
                         const Counts& c) {
  auto& m = f.model;
  blocks.insert(blocks.end(), {{m.means.data(), 4 * c.means()},
                               {m.basis.data(), 4 * c.basis()},
                               {m.assignment.data(), 4 * c.v},
                               {m.weights.data(), 4 * c.weights()},
                               {pca_count.data(), 4 * c.k},
                               {f.cluster_size.data(), 4 * c.k},
                               {f.cluster_error.data(), 8 * c.k},
                               {f.vertex_error.data(), 4 * c.v},
                               {f.reference.data(), 4 * c.reference_values()},
                               {f.supercluster_of.data(), c.superclusters ? 4 * c.k : 0}});
}

// ---- Validation shared by the writer (InternalError) and the reader (InputError) ------------

std::string finite_problem(const char* name, double v) {
  if (!std::isfinite(v)) return std::string(name) + " is " + number_text(v) + ", not finite";
  if (v < 0) return std::string(name) + " is " + number_text(v) + ", negative";
  return "";
}

// The first problem of a header, or "" when it is valid (see docs/file-formats.md).
std::string header_problem(const CpcaHeader& h) {
  // The source bake: the rules of BakeHeader (host/io/bake_file.h).
  if (std::string p = transfer_fields_problem(h.kind, h.channels, h.light_order, h.exit_order);
      !p.empty())
    return p;
  if (std::string p = up_problem(h.up); !p.empty()) return p;
  const NamedString strings[] = {{"material", &h.material},
                                 {"projection", &h.projection},
                                 {"bake options", &h.bake_options_json},
                                 {"options", &h.options_json}};
  if (std::string p = strings_problem(strings); !p.empty()) return p;
  // The compression.
  const auto method = static_cast<std::uint32_t>(h.method);
  if (method >= kMethodCount)
    return "unknown method " + std::to_string(method) + " (0 vq, 1 static, 2 iterative)";
  if (h.max_pca > static_cast<std::uint32_t>(cpca::kMaxPca))
    return "max_pca " + std::to_string(h.max_pca) + " is more than " +
           std::to_string(cpca::kMaxPca);
  if (h.clusters > h.vertices)
    return std::to_string(h.clusters) + " clusters for " + std::to_string(h.vertices) +
           " vertices (K' is at most the number of points)";
  if (h.vertices > 0 && h.clusters == 0)
    return "0 clusters for " + std::to_string(h.vertices) + " vertices";
  const std::pair<const char*, double> figures[] = {{"squared error", h.squared_error},
                                                    {"data squared norm", h.data_squared_norm},
                                                    {"relative error", h.relative_error},
                                                    {"seconds", h.seconds}};
  for (const auto& [name, v] : figures)
    if (std::string p = finite_problem(name, v); !p.empty()) return p;
  // Section 5: superclusters and coherence.
  if (h.superclusters == 0 && h.max_clusters_per_draw != 0)
    return "max clusters per draw is " + std::to_string(h.max_clusters_per_draw) +
           " without superclusters";
  if (h.superclusters > 0 && (h.max_clusters_per_draw == 0 ||
                              h.max_clusters_per_draw > h.clusters || h.superclusters > h.clusters))
    return std::to_string(h.superclusters) + " superclusters of at most " +
           std::to_string(h.max_clusters_per_draw) + " clusters for " + std::to_string(h.clusters) +
           " clusters";
  const std::pair<const char*, double> coherence[] = {
      {"coherence", h.coherence},
      {"error before coherence", h.error_before_coherence},
      {"overdraw before coherence", h.overdraw_before_coherence}};
  for (const auto& [name, v] : coherence)
    if (std::string p = finite_problem(name, v); !p.empty()) return p;
  if (h.overdraw_before_coherence < 1)
    return "overdraw before coherence is " + number_text(h.overdraw_before_coherence) + ", below 1";
  return "";
}

// "N of M <name> values are NaN or infinite (the first at <where(i)>)" or "".
template <class T, class Where>
std::string non_finite_problem(const char* name, const std::vector<T>& values, Where where) {
  std::size_t bad = 0, first = 0;
  for (std::size_t i = 0; i < values.size(); ++i)
    if (!std::isfinite(values[i])) {
      if (bad++ == 0) first = i;
    }
  if (bad == 0) return "";
  return std::to_string(bad) + " of " + std::to_string(values.size()) + " " + name +
         " values are NaN or infinite (the first at " + where(first) + ")";
}

// The first problem of the model's values and the per-cluster and per-vertex figures, or "".
// Sizes have been checked (check_sizes or the reader's allocation from the header).
std::string values_problem(const CpcaFile& f) {
  const cpca::Model& m = f.model;
  const std::size_t k_count = m.clusters, v_count = m.points, d = m.dims;
  const auto stride = static_cast<std::size_t>(m.max_pca);
  for (std::size_t k = 0; k < k_count; ++k) {
    const int n = m.pca_count[k];
    if (n < 0 || n > m.max_pca)
      return "cluster " + std::to_string(k) + " has n' = " + std::to_string(n) +
             " PCA vectors, not in [0, max_pca = " + std::to_string(m.max_pca) + "]";
  }
  std::vector<std::uint32_t> sizes(k_count, 0);
  for (std::size_t p = 0; p < v_count; ++p) {
    const std::uint32_t id = m.assignment[p];
    if (id >= k_count)
      return "the cluster id " + std::to_string(id) + " of " + vertex_text(p) +
             " is not below the " + std::to_string(k_count) + " clusters";
    ++sizes[id];
  }
  for (std::size_t k = 0; k < k_count; ++k)
    if (f.cluster_size[k] != sizes[k])
      return "the size of cluster " + std::to_string(k) + " is " +
             std::to_string(f.cluster_size[k]) + ", but " + std::to_string(sizes[k]) +
             " vertices have that cluster id";
  const auto at = [](const char* a, std::size_t i, const char* b, std::size_t j) {
    return std::string(a) + " " + std::to_string(i) + ", " + b + " " + std::to_string(j);
  };
  const std::string problems[] = {
      non_finite_problem("mean", m.means,
                         [&](std::size_t i) { return at("cluster", i / d, "element", i % d); }),
      non_finite_problem("basis", m.basis,
                         [&](std::size_t i) {
                           return "cluster " + std::to_string(i / d / stride) + ", " +
                                  at("vector", i / d % stride, "element", i % d);
                         }),
      non_finite_problem(
          "weight", m.weights,
          [&](std::size_t i) { return at("vertex", i / stride, "weight", i % stride); }),
      non_finite_problem("cluster error", f.cluster_error,
                         [](std::size_t i) { return "cluster " + std::to_string(i); }),
      non_finite_problem("vertex error", f.vertex_error,
                         [](std::size_t i) { return vertex_text(i); }),
      non_finite_problem("reference", f.reference,
                         [&](std::size_t i) { return at("vertex", i / d, "element", i % d); })};
  for (const std::string& p : problems)
    if (!p.empty()) return p;
  // Padding: basis rows >= n'_k and weights >= n'_{c(p)} are zero.
  for (std::size_t k = 0; k < k_count; ++k)
    for (std::size_t i = static_cast<std::size_t>(m.pca_count[k]); i < stride; ++i)
      for (std::size_t j = 0; j < d; ++j)
        if (const float x = m.basis[(k * stride + i) * d + j]; x != 0.0f)
          return "basis vector " + std::to_string(i) + " of cluster " + std::to_string(k) +
                 " (n' = " + std::to_string(m.pca_count[k]) + ") is padding but its element " +
                 std::to_string(j) + " is " + number_text(x) + ", not zero";
  for (std::size_t p = 0; p < v_count; ++p) {
    const std::uint32_t k = m.assignment[p];
    for (std::size_t i = static_cast<std::size_t>(m.pca_count[k]); i < stride; ++i)
      if (const float x = m.weights[p * stride + i]; x != 0.0f)
        return "weight " + std::to_string(i) + " of " + vertex_text(p) + " (cluster " +
               std::to_string(k) + ", n' = " + std::to_string(m.pca_count[k]) +
               ") is padding but is " + number_text(x) + ", not zero";
  }
  for (std::size_t k = 0; k < k_count; ++k)
    if (f.cluster_error[k] < 0)
      return "the error of cluster " + std::to_string(k) + " is " +
             number_text(f.cluster_error[k]) + ", negative";
  for (std::size_t p = 0; p < v_count; ++p)
    if (f.vertex_error[p] < 0)
      return "the error of " + vertex_text(p) + " is " + number_text(f.vertex_error[p]) +
             ", negative";
  // Superclusters: every id below S used, none holding more than the budget.
  if (const std::size_t s = f.header.superclusters; s > 0) {
    std::vector<std::uint32_t> members(s, 0);
    for (std::size_t k = 0; k < k_count; ++k) {
      const std::uint32_t id = f.supercluster_of[k];
      if (id >= s)
        return "the supercluster id " + std::to_string(id) + " of cluster " + std::to_string(k) +
               " is not below the " + std::to_string(s) + " superclusters";
      ++members[id];
    }
    for (std::size_t i = 0; i < s; ++i)
      if (members[i] == 0 || members[i] > f.header.max_clusters_per_draw)
        return "supercluster " + std::to_string(i) + " has " + std::to_string(members[i]) +
               " clusters, not in [1, " + std::to_string(f.header.max_clusters_per_draw) + "]";
  }
  return "";
}

std::string count_text(std::size_t have, std::uint64_t need, const char* what) {
  return std::to_string(have) + " " + what + ", the header needs " + std::to_string(need);
}

// Sizes of an in-memory CpcaFile against its header; InternalError naming `who` otherwise.
void check_sizes(const char* who, const CpcaFile& f) {
  const std::string w = who;
  const CpcaHeader& h = f.header;
  if (const std::string p = header_problem(h); !p.empty())
    throw InternalError(w + ": invalid header: " + p);
  if (const std::string p = mesh_size_problem(f.mesh, h.vertices, h.triangles); !p.empty())
    throw InternalError(w + ": " + p);
  if (!f.mesh.has_frames() && !f.mesh.positions.empty())
    throw InternalError(w + ": the mesh has no normals, tangents and bitangents");
  if (h.albedo != f.mesh.has_albedo())
    throw InternalError(w + ": the header's albedo flag disagrees with the mesh's albedo");
  const cpca::Model& m = f.model;
  if (m.points != h.vertices || m.dims != h.dims() || m.clusters != h.clusters || m.max_pca < 0 ||
      static_cast<std::uint32_t>(m.max_pca) != h.max_pca)
    throw InternalError(w + ": the model has " + std::to_string(m.points) + " points of " +
                        std::to_string(m.dims) + " dims, " + std::to_string(m.clusters) +
                        " clusters and max_pca " + std::to_string(m.max_pca) +
                        "; the header says " + std::to_string(h.vertices) + ", " +
                        std::to_string(h.dims()) + ", " + std::to_string(h.clusters) + " and " +
                        std::to_string(h.max_pca));
  const Counts c = counts_of(h);
  const std::pair<std::size_t, std::uint64_t> sizes[] = {
      {m.pca_count.size(), c.k},
      {m.means.size(), c.means()},
      {m.basis.size(), c.basis()},
      {m.assignment.size(), c.v},
      {m.weights.size(), c.weights()},
      {f.cluster_size.size(), c.k},
      {f.cluster_error.size(), c.k},
      {f.vertex_error.size(), c.v},
      {f.reference.size(), c.reference_values()},
      {f.supercluster_of.size(), c.superclusters ? c.k : 0}};
  const char* names[] = {"n' counts",        "mean values",     "basis values",   "cluster ids",
                         "weights",          "cluster sizes",   "cluster errors", "vertex errors",
                         "reference values", "supercluster ids"};
  for (std::size_t i = 0; i < std::size(sizes); ++i)
    if (sizes[i].first != sizes[i].second)
      throw InternalError(w + ": " + count_text(sizes[i].first, sizes[i].second, names[i]));
}

// Everything write_cpca requires; InternalError naming `who` otherwise.
void check_consistent(const char* who, const CpcaFile& f) {
  check_sizes(who, f);
  const std::string w = who;
  if (const std::string p = mesh_problem(f.mesh); !p.empty())
    throw InternalError(w + ": invalid mesh: " + p);
  if (const std::string p = values_problem(f); !p.empty())
    throw InternalError(w + ": invalid model: " + p);
  if (const std::string p = mesh_checksum_problem(f.header.mesh_checksum, mesh_checksum(f.mesh));
      !p.empty())
    throw InternalError(w + ": " + p);
}

// Mean distinct clusters per triangle of the file's model (ids and indices already checked).
double model_overdraw(const CpcaFile& f) {
  return cpca::overdraw(f.model.assignment, f.mesh.triangle_indices(), f.mesh.triangles.size());
}

// Options as a JSON object (no JSON library in prt_io; every value is a number, a bool or one
// of three fixed names, so nothing needs escaping).
std::string options_json(const cpca::Options& o) {
  const auto method = static_cast<std::uint32_t>(o.method);
  return std::string("{\"clusters\": ") + std::to_string(o.clusters) +
         ", \"pca\": " + std::to_string(o.pca) + ", \"pca_max\": " + std::to_string(o.pca_max) +
         ", \"method\": \"" + method_name(method) +
         "\", \"adaptive\": " + (o.adaptive ? "true" : "false") +
         ", \"target_error\": " + number_text(o.target_error) +
         ", \"max_iterations\": " + std::to_string(o.max_iterations) +
         ", \"lloyd_iterations\": " + std::to_string(o.lloyd_iterations) +
         ", \"seed\": " + std::to_string(o.seed) + ", \"threads\": " + std::to_string(o.threads) +
         "}";
}

}  // namespace

// ---- Public API -------------------------------------------------------------------------------

std::uint32_t CpcaHeader::rows() const {
  return transfer_rows(kind, light_order, exit_order, "CpcaHeader::rows");
}

std::uint32_t CpcaHeader::cols() const { return transfer_cols(light_order); }

std::uint64_t CpcaHeader::dims() const { return std::uint64_t{channels} * rows() * cols(); }

std::size_t cpca_point_dims(const BakeHeader& header) {
  return std::size_t{header.channels} * header.rows() * header.cols();
}

cpca::Model compress_bake(const BakeFile& bake, const cpca::Options& options, cpca::Stats* stats,
                          const cpca::Progress& progress, cpca::CpcaShare* share) {
  return cpca::compress(bake.transfer.data(), bake.header.vertices, cpca_point_dims(bake.header),
                        options, stats, progress, share);
}

namespace {

// make_cpca_file of a header, its transfer (vertices x dims floats), mesh and model, the last
// two taken over; reference is the stored copy (empty without keep_reference).
CpcaFile make_file(const BakeHeader& b, std::span<const float> transfer, Mesh mesh,
                   cpca::Model taken, std::vector<float> reference, const cpca::Stats& stats,
                   const cpca::Options& options, bool keep_reference) {
  CpcaFile f;
  f.model = std::move(taken);
  const cpca::Model& model = f.model;
  const std::size_t v_count = b.vertices;
  const std::size_t d = cpca_point_dims(b);
  if (transfer.size() != v_count * d || mesh.positions.size() != v_count)
    throw InternalError("make_cpca_file: the bake has " + std::to_string(transfer.size()) +
                        " transfer values and " + std::to_string(mesh.positions.size()) +
                        " positions, its header needs " + std::to_string(v_count * d) + " and " +
                        std::to_string(v_count));
  if (model.points != v_count || model.dims != d)
    throw InternalError("make_cpca_file: the model has " + std::to_string(model.points) +
                        " points of " + std::to_string(model.dims) + " dims, the bake " +
                        std::to_string(v_count) + " vertices of " + std::to_string(d));
  if (model.clusters > std::numeric_limits<std::uint32_t>::max() || model.max_pca < 0 ||
      model.max_pca > cpca::kMaxPca)
    throw InternalError("make_cpca_file: impossible model: " + std::to_string(model.clusters) +
                        " clusters, max_pca " + std::to_string(model.max_pca));
  const std::size_t k_count = model.clusters, stride = static_cast<std::size_t>(model.max_pca);

  CpcaHeader& h = f.header;
  h.version = kCpcaVersion;
  h.kind = b.kind;
  h.vertices = b.vertices;
  h.triangles = b.triangles;
  h.channels = b.channels;
  h.light_order = b.light_order;
  h.exit_order = b.exit_order;
  h.rays = b.rays;
  h.bounces = b.bounces;
  h.shadows = b.shadows;
  h.up = b.up;
  h.mesh_checksum = b.mesh_checksum;
  h.material = b.material;
  h.projection = b.projection;
  h.bake_options_json = b.options_json;
  h.method = options.method;
  h.adaptive = options.adaptive;
  h.clusters = static_cast<std::uint32_t>(k_count);
  h.max_pca = static_cast<std::uint32_t>(stride);
  h.iterations = static_cast<std::uint32_t>(std::max(stats.iterations, 0));
  h.seed = options.seed;
  h.seconds = stats.seconds;
  h.options_json = options_json(options);
  h.has_reference = keep_reference;
  h.albedo = b.albedo;
  f.mesh = std::move(mesh);
  f.cluster_size.assign(k_count, 0);
  f.cluster_error.assign(k_count, 0.0);
  f.vertex_error.assign(v_count, 0.0f);
  f.reference = std::move(reference);
  // Sizes first (values are checked at the end, by check_consistent).
  check_sizes("make_cpca_file", f);
  for (std::size_t p = 0; p < v_count; ++p)
    if (model.assignment[p] >= k_count)
      throw InternalError("make_cpca_file: invalid model: the cluster id " +
                          std::to_string(model.assignment[p]) + " of vertex " + std::to_string(p) +
                          " is not below the " + std::to_string(k_count) + " clusters");
  for (std::size_t k = 0; k < k_count; ++k)
    if (model.pca_count[k] < 0 || model.pca_count[k] > model.max_pca)
      throw InternalError("make_cpca_file: invalid model: cluster " + std::to_string(k) +
                          " has n' = " + std::to_string(model.pca_count[k]));

  // x~_p = x_0 + sum_{i < n'} w_p^i x_i, in double; vertex_error_p = |x_p - x~_p|^2.
  std::vector<double> error(v_count, 0.0), recon(d);
  double total = 0, norm = 0;
  for (std::size_t p = 0; p < v_count; ++p) {
    const std::size_t k = model.assignment[p];
    const float* mean = model.means.data() + k * d;
    for (std::size_t j = 0; j < d; ++j) recon[j] = mean[j];
    const auto n = static_cast<std::size_t>(model.pca_count[k]);
    for (std::size_t i = 0; i < n; ++i) {
      const double w = model.weights[p * stride + i];
      const float* x = model.basis.data() + (k * stride + i) * d;
      for (std::size_t j = 0; j < d; ++j) recon[j] += w * x[j];
    }
    const float* x = transfer.data() + p * d;
    double e = 0, s = 0;
    for (std::size_t j = 0; j < d; ++j) {
      const double diff = double{x[j]} - recon[j];
      e += diff * diff;
      s += double{x[j]} * x[j];
    }
    error[p] = e;
    total += e;
    norm += s;
  }
  for (std::size_t p = 0; p < v_count; ++p) f.vertex_error[p] = static_cast<float>(error[p]);

  // Stats without per-cluster figures are treated as absent: every figure is recomputed.
  if (stats.cluster_size.empty() && stats.cluster_error.empty()) {
    for (std::size_t p = 0; p < v_count; ++p) {
      ++f.cluster_size[model.assignment[p]];
      f.cluster_error[model.assignment[p]] += error[p];
    }
    h.squared_error = total;
    h.data_squared_norm = norm;
    h.relative_error = norm > 0 ? total / norm : 0.0;
  } else {
    if (stats.cluster_size.size() != k_count || stats.cluster_error.size() != k_count)
      throw InternalError("make_cpca_file: the stats have " +
                          std::to_string(stats.cluster_size.size()) + " cluster sizes and " +
                          std::to_string(stats.cluster_error.size()) +
                          " cluster errors, the model " + std::to_string(k_count) + " clusters");
    f.cluster_size = stats.cluster_size;
    f.cluster_error = stats.cluster_error;
    h.squared_error = stats.squared_error;
    h.data_squared_norm = stats.data_squared_norm;
    h.relative_error = stats.relative_error;
  }
  // No coherence pass yet: "before" is the model itself (the caller overwrites these after one).
  h.error_before_coherence = h.squared_error;
  h.overdraw_before_coherence = model_overdraw(f);
  check_consistent("make_cpca_file", f);
  return f;
}

}  // namespace

CpcaFile make_cpca_file(const BakeFile& bake, const cpca::Model& model, const cpca::Stats& stats,
                        const cpca::Options& options, bool keep_reference) {
  return make_file(bake.header, bake.transfer, bake.mesh, model,
                   keep_reference ? bake.transfer : std::vector<float>{}, stats, options,
                   keep_reference);
}

CpcaFile make_cpca_file(BakeFile&& bake, cpca::Model&& model, const cpca::Stats& stats,
                        const cpca::Options& options, bool keep_reference) {
  const std::span<const float> transfer(bake.transfer);  // the buffer moves with the vector
  std::vector<float> reference = keep_reference ? std::move(bake.transfer) : std::vector<float>{};
  CpcaFile f = make_file(bake.header, transfer, std::move(bake.mesh), std::move(model),
                         std::move(reference), stats, options, keep_reference);
  bake.transfer = {};
  bake.mesh = {};
  return f;
}

void write_cpca(const std::string& path, const CpcaFile& file) {
  check_consistent("write_cpca", file);
  const CpcaHeader& h = file.header;
  const Counts c = counts_of(h);
  const Checked payload = payload_bytes(c);
  PRT_CHECK(payload.ok);  // the arrays exist in memory with these sizes

  ByteWriter w = begin_header(kFormat);
  w.u64(payload.v);
  w.u64(h.mesh_checksum);
  w.u64(h.seed);
  w.f64(h.squared_error);
  w.f64(h.data_squared_norm);
  w.f64(h.relative_error);
  w.f64(h.seconds);
  write_bake_fields(w, h);
  for (std::uint32_t v :
       {static_cast<std::uint32_t>(h.dims()), h.rays, h.bounces, std::uint32_t{h.shadows},
        static_cast<std::uint32_t>(h.method), std::uint32_t{h.adaptive}, h.clusters, h.max_pca,
        h.iterations, std::uint32_t{h.has_reference}, up_code(h.up), h.superclusters,
        h.max_clusters_per_draw})
    w.u32(v);
  w.f64(h.coherence);
  w.f64(h.error_before_coherence);
  w.f64(h.overdraw_before_coherence);
  w.u32(std::uint32_t{h.albedo});
  w.string(h.material);
  w.string(h.projection);
  w.string(h.bake_options_json);
  w.string(h.options_json);
  end_header(w);

  const cpca::Model& m = file.model;
  std::vector<std::uint32_t> pca_count(m.pca_count.begin(), m.pca_count.end());
  std::vector<ConstBlock> blocks = mesh_blocks(file.mesh, c.v, c.t);
  append_model_blocks(blocks, file, pca_count, c);
  blocks.push_back(albedo_block(file.mesh));
  write_file(path, w, blocks, payload.v);
}

CpcaFile read_cpca(const std::string& path) {
  ReadOnlyFd fd(path);
  const HeaderSection section = read_header_section(path, fd, kFormat);

  CpcaFile f;
  CpcaHeader& h = f.header;
  h.version = section.version;
  ByteReader r(path, section.bytes, "inconsistent .cpca header: ");
  const std::uint64_t payload_size = r.u64();
  h.mesh_checksum = r.u64();
  h.seed = r.u64();
  h.squared_error = r.f64();
  h.data_squared_norm = r.f64();
  h.relative_error = r.f64();
  h.seconds = r.f64();
  const auto [rows, cols] = read_bake_fields(r, h);
  const std::uint32_t dims = r.u32();
  h.rays = r.u32();
  h.bounces = r.u32();
  const std::uint32_t shadows = r.u32();
  h.method = static_cast<cpca::Method>(r.u32());
  const std::uint32_t adaptive = r.u32();
  h.clusters = r.u32();
  h.max_pca = r.u32();
  h.iterations = r.u32();
  const std::uint32_t has_reference = r.u32();
  h.up = read_up(r, h.version);
  if (h.version >= kFirstVersionWithSuperclusters) {
    h.superclusters = r.u32();
    h.max_clusters_per_draw = r.u32();
    h.coherence = r.f64();
    h.error_before_coherence = r.f64();
    h.overdraw_before_coherence = r.f64();
  } else {
    h.error_before_coherence = h.squared_error;
  }
  h.albedo = read_albedo_flag(r, h.version, kFirstCpcaVersionWithAlbedo);
  h.material = r.string("the material");
  h.projection = r.string("the projection");
  h.bake_options_json = r.string("the bake options");
  h.options_json = r.string("the options");
  r.padding();
  const std::pair<const char*, std::uint32_t> flags[] = {
      {"shadows", shadows}, {"adaptive", adaptive}, {"has_reference", has_reference}};
  for (const auto& [name, value] : flags)
    if (value > 1) r.fail(std::string(name) + " is " + std::to_string(value) + ", not 0 or 1");
  h.shadows = shadows != 0;
  h.adaptive = adaptive != 0;
  h.has_reference = has_reference != 0;
  if (const std::string p = header_problem(h); !p.empty()) r.fail(p);
  if (const std::string p = scene_fields_problem(h.vertices, h.triangles, h.rays, h.bounces,
                                                 h.material, h.projection);
      !p.empty())
    r.fail(p);
  if (rows != h.rows() || cols != h.cols() || dims != h.dims())
    r.fail("a " + std::string(to_string(h.kind)) + " bake of " + std::to_string(h.channels) +
           " channels, light order " + std::to_string(h.light_order) + " and exit order " +
           std::to_string(h.exit_order) + " has " + std::to_string(h.rows()) + " x " +
           std::to_string(h.cols()) + " matrices and " + std::to_string(h.dims()) +
           " dims, the header says " + std::to_string(rows) + " x " + std::to_string(cols) +
           " and " + std::to_string(dims));
  const Counts c = counts_of(h);
  const Checked needed = payload_bytes(c);
  if (!needed.ok) r.fail("the counts need a payload of more than 2^64 bytes");
  if (payload_size != needed.v)
    r.fail("payload size " + std::to_string(payload_size) + " disagrees with the " +
           std::to_string(needed.v) + " bytes the counts need");

  if (payload_size > std::numeric_limits<std::uint64_t>::max() - section.payload_offset - kCrcBytes)
    r.fail("payload size " + std::to_string(payload_size) + " is impossibly large");

  // Payload: sizes first, so that a damaged count never allocates more than the file holds.
  check_file_size(path, kFormat, section, payload_size);
  Mesh& mesh = f.mesh;
  cpca::Model& m = f.model;
  std::vector<Block> blocks = resize_mesh(mesh, h.vertices, h.triangles);
  m.points = c.v;
  m.dims = c.d;
  m.clusters = c.k;
  m.max_pca = static_cast<int>(c.m);
  m.means.resize(c.means());
  m.basis.resize(c.basis());
  m.assignment.resize(c.v);
  m.weights.resize(c.weights());
  std::vector<std::uint32_t> pca_count(c.k);
  f.cluster_size.resize(c.k);
  f.cluster_error.resize(c.k);
  f.vertex_error.resize(c.v);
  f.reference.resize(c.reference_values());
  f.supercluster_of.resize(c.superclusters ? c.k : 0);
  append_model_blocks(blocks, f, pca_count, c);
  blocks.push_back(resize_albedo(mesh, h.albedo, h.vertices));
  read_payload(path, kFormat, fd, section, blocks);

  // Values: the checksums prove the bytes are what was written, these prove it was valid.
  if (const std::string p = mesh_problem(mesh); !p.empty())
    throw InputError(path, "invalid .cpca payload: " + p);
  m.pca_count.resize(c.k);
  for (std::size_t k = 0; k < c.k; ++k) {
    if (pca_count[k] > h.max_pca)
      throw InputError(path, "invalid .cpca payload: cluster " + std::to_string(k) +
                                 " has n' = " + std::to_string(pca_count[k]) +
                                 " PCA vectors, not in [0, max_pca = " + std::to_string(h.max_pca) +
                                 "]");
    m.pca_count[k] = static_cast<int>(pca_count[k]);
  }
  if (const std::string p = values_problem(f); !p.empty())
    throw InputError(path, "invalid .cpca payload: " + p);
  check_mesh_checksum(path, kFormat, mesh, h.mesh_checksum);
  if (h.version < kFirstVersionWithSuperclusters) h.overdraw_before_coherence = model_overdraw(f);
  return f;
}

std::vector<NpyExport> export_cpca_npy(const CpcaFile& file, const std::string& out_dir) {
  check_sizes("export_cpca_npy", file);
  return write_npy_set(out_dir, [&](const std::string& dir) {
    const CpcaHeader& h = file.header;
    const cpca::Model& m = file.model;
    const std::size_t v = h.vertices, k = h.clusters, mp = h.max_pca;
    const std::size_t ch = h.channels, rows = h.rows(), cols = h.cols();
    std::vector<NpyExport> written = export_mesh_npy(file.mesh, v, h.triangles, dir);
    const auto f32 = [&](const char* name, const float* data, std::vector<std::size_t> shape) {
      written.push_back({path_in(dir, name), npy::kFloat32, std::move(shape)});
      npy::write_f32(written.back().path, data, written.back().shape);
    };
    const auto u32 = [&](const char* name, const std::uint32_t* data,
                         std::vector<std::size_t> shape) {
      written.push_back({path_in(dir, name), npy::kUint32, std::move(shape)});
      npy::write_u32(written.back().path, data, written.back().shape);
    };
    u32("cluster_ids.npy", m.assignment.data(), {v});
    f32("weights.npy", m.weights.data(), {v, mp});
    f32("means.npy", m.means.data(), {k, ch, rows, cols});
    f32("basis.npy", m.basis.data(), {k, mp, ch, rows, cols});
    std::vector<std::uint32_t> counts(m.pca_count.size());
    for (std::size_t i = 0; i < counts.size(); ++i) {
      if (m.pca_count[i] < 0)
        throw InternalError("export_cpca_npy: cluster " + std::to_string(i) +
                            " has n' = " + std::to_string(m.pca_count[i]));
      counts[i] = static_cast<std::uint32_t>(m.pca_count[i]);
    }
    u32("pca_counts.npy", counts.data(), {k});
    f32("vertex_error.npy", file.vertex_error.data(), {v});
    if (h.has_reference) f32("reference.npy", file.reference.data(), {v, ch, rows, cols});
    return written;
  });
}

std::string sniff_file_type(const std::string& path) {
  ReadOnlyFd fd(path);  // refuses directories and other non-regular files
  static_assert(kBakeMagicBytes == kCpcaMagicBytes);
  unsigned char magic[kCpcaMagicBytes];
  if (fd.read_at(magic, sizeof magic, 0) != sizeof magic) return "";
  if (std::memcmp(magic, kBakeMagic, kBakeMagicBytes) == 0) return "prtb";
  if (std::memcmp(magic, kCpcaMagic, kCpcaMagicBytes) == 0) return "cpca";
  return "";
}

}  // namespace prt

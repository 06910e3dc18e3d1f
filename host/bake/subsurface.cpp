#include "host/bake/subsurface.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numbers>
#include <numeric>

#include "host/core/error.h"
#include "host/core/parallel.h"
#include "host/core/sh.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_scale.h"

namespace prt {
namespace {

using Clock = std::chrono::steady_clock;

// Vertices per gather launch (and per progress report).
constexpr std::size_t kGatherChunk = 4096;

// A third of each triangle's area to each of its corners.
std::vector<double> vertex_areas(const Mesh& mesh) {
  std::vector<double> area(mesh.positions.size(), 0.0);
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.positions[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.positions[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.positions[t[2]].cast<double>();
    const double third = (b - a).cross(c - a).norm() / 6.0;
    for (int i = 0; i < 3; ++i) area[t[i]] += third;
  }
  return area;
}

// The kd-tree: median splits on the longest axis of the points' bounding box (ties by index,
// so the tree depends on the points only), emitted depth first.
class TreeBuilder {
 public:
  TreeBuilder(const Mesh& mesh, const std::vector<double>& area, const std::vector<float>& irr,
              std::size_t width, DipoleScene& s)
      : area_(area), irr_(irr), width_(width), s_(s) {
    pos_.reserve(mesh.positions.size());
    for (const auto& p : mesh.positions) pos_.push_back(p.cast<double>());
    order_.resize(pos_.size());
    std::iota(order_.begin(), order_.end(), 0u);
  }

  void build() {
    std::vector<double> sum(width_);
    node(0, order_.size(), sum);
  }

 private:
  // Builds the subtree of order_[begin, end) and adds its sum of A_j t_j to `sum`.
  void node(std::size_t begin, std::size_t end, std::vector<double>& sum) {
    const std::size_t n = s_.node_link.size() / 2;
    s_.node_geom.resize(s_.node_geom.size() + 4);
    s_.node_link.resize(s_.node_link.size() + 2);
    if (end - begin == 1) {
      const std::uint32_t j = order_[begin];
      for (int i = 0; i < 3; ++i) s_.node_geom[4 * n + static_cast<std::size_t>(i)] = static_cast<float>(pos_[j][i]);
      s_.node_geom[4 * n + 3] = 0.0f;
      s_.node_link[2 * n] = static_cast<std::int32_t>(n + 1);
      s_.node_link[2 * n + 1] = static_cast<std::int32_t>(j);
      const float* t = irr_.data() + j * width_;
      for (std::size_t i = 0; i < width_; ++i) sum[i] += area_[j] * double(t[i]);
      return;
    }
    Eigen::Vector3d lo = pos_[order_[begin]], hi = lo, weighted = Eigen::Vector3d::Zero(),
                    plain = Eigen::Vector3d::Zero();
    double a = 0;
    for (std::size_t k = begin; k < end; ++k) {
      const std::uint32_t j = order_[k];
      lo = lo.cwiseMin(pos_[j]);
      hi = hi.cwiseMax(pos_[j]);
      weighted += area_[j] * pos_[j];
      plain += pos_[j];
      a += area_[j];
    }
    const Eigen::Vector3d centre =
        a > 0 ? Eigen::Vector3d(weighted / a) : Eigen::Vector3d(plain / double(end - begin));
    double radius = 0;
    for (std::size_t k = begin; k < end; ++k)
      radius = std::max(radius, (pos_[order_[k]] - centre).norm());
    int axis = 0;
    (hi - lo).maxCoeff(&axis);
    const std::size_t mid = begin + (end - begin) / 2;
    std::nth_element(order_.begin() + static_cast<std::ptrdiff_t>(begin),
                     order_.begin() + static_cast<std::ptrdiff_t>(mid),
                     order_.begin() + static_cast<std::ptrdiff_t>(end),
                     [&](std::uint32_t x, std::uint32_t y) {
                       return pos_[x][axis] < pos_[y][axis] ||
                              (pos_[x][axis] == pos_[y][axis] && x < y);
                     });
    const std::size_t aggregate = s_.aggregates.size() / width_;
    s_.aggregates.resize(s_.aggregates.size() + width_);
    std::vector<double> mine(width_, 0.0);
    node(begin, mid, mine);
    node(mid, end, mine);
    for (int i = 0; i < 3; ++i) s_.node_geom[4 * n + static_cast<std::size_t>(i)] = static_cast<float>(centre[i]);
    // Rounded up so that the float radius still bounds every point.
    s_.node_geom[4 * n + 3] = std::nextafter(static_cast<float>(radius),
                                             std::numeric_limits<float>::infinity());
    s_.node_link[2 * n] = static_cast<std::int32_t>(s_.node_link.size() / 2);
    s_.node_link[2 * n + 1] = -1 - static_cast<std::int32_t>(aggregate);
    for (std::size_t i = 0; i < width_; ++i) {
      s_.aggregates[aggregate * width_ + i] = static_cast<float>(mine[i]);
      sum[i] += mine[i];
    }
  }

  std::vector<Eigen::Vector3d> pos_;
  const std::vector<double>& area_;
  const std::vector<float>& irr_;
  std::size_t width_;
  DipoleScene& s_;
  std::vector<std::uint32_t> order_;
};

}  // namespace

void check_subsurface_kind(const BakeOptions& o) {
  const bool layer = o.material.kind != Material::Kind::Lambert;
  if (o.kind == TransferKind::Incident)
    throw InputError::value("kind", "a subsurface material cannot be baked as incident transfer "
                                    "(its light is not a BRDF the renderer can apply): use kind "
                                    "diffuse, or exit with a +phong/+ward layer");
  if (o.kind == TransferKind::Diffuse && layer)
    throw InputError::value("kind", "a subsurface material with a glossy layer (" +
                                        to_string(o.material) + ") needs kind exit");
  if (o.kind == TransferKind::Exit && !layer)
    throw InputError::value("kind", "kind exit of a subsurface material needs a glossy layer "
                                    "(add +phong:EXPONENT or +ward:ALPHA): without one its light "
                                    "is view independent, transfer vectors (kind diffuse)");
}

namespace {

bool grey(const Medium& m) {
  return m.sigma_s[0] == m.sigma_s[1] && m.sigma_s[1] == m.sigma_s[2] &&
         m.sigma_a[0] == m.sigma_a[1] && m.sigma_a[1] == m.sigma_a[2];
}

}  // namespace

DipoleScene make_dipole_scene(const Mesh& input, const Medium& input_medium,
                              const std::vector<float>& irradiance, int in_channels, int coeffs,
                              const DipoleTreeOptions& tree) {
  // The range-scaled frame: lengths x 2^k, coefficients x 2^-k (exact), as the ray passes.
  const int k = range_exponent(input);
  const Mesh scaled_mesh = k == 0 ? Mesh() : scale_by_power_of_two(input, k);
  const Mesh& mesh = k == 0 ? input : scaled_mesh;
  Medium medium = input_medium;
  medium.sigma_s *= std::ldexp(1.0, -k);
  medium.sigma_a *= std::ldexp(1.0, -k);
  DipoleScene s;
  s.coeffs = coeffs;
  s.in_channels = in_channels;
  const std::size_t V = mesh.positions.size();
  const std::size_t width = static_cast<std::size_t>(in_channels * coeffs);
  if (irradiance.size() != V * width)
    throw InternalError("make_dipole_scene: irradiance size disagrees with the mesh");
  const std::vector<double> area = vertex_areas(mesh);
  s.points.resize(4 * V);
  for (std::size_t v = 0; v < V; ++v) {
    for (int i = 0; i < 3; ++i) s.points[4 * v + static_cast<std::size_t>(i)] = mesh.positions[v][i];
    s.points[4 * v + 3] = static_cast<float>(area[v]);
  }
  s.irradiance = irradiance;
  double sigma_max = 0, cutoff = 0;
  Dipole d[3];
  for (int c = 0; c < 3; ++c) {
    d[c] = make_dipole(medium, c);
    sigma_max = std::max(sigma_max, d[c].sigma_tr);
    s.channel[PRT_DIPOLE_CHANNEL_FLOATS * c] = static_cast<float>(d[c].alpha / (4 * std::numbers::pi));
    s.channel[PRT_DIPOLE_CHANNEL_FLOATS * c + 1] = static_cast<float>(d[c].sigma_tr);
    s.channel[PRT_DIPOLE_CHANNEL_FLOATS * c + 2] = static_cast<float>(d[c].z_r);
    s.channel[PRT_DIPOLE_CHANNEL_FLOATS * c + 3] = static_cast<float>(d[c].z_v);
    if (tree.tail_fraction > 0)
      cutoff = std::max(cutoff, d[c].radius_holding(1 - tree.tail_fraction));
  }
  s.self_weight.resize(3 * V);
  for (std::size_t v = 0; v < V; ++v)
    for (int c = 0; c < 3; ++c)
      s.self_weight[3 * v + static_cast<std::size_t>(c)] =
          static_cast<float>(d[c].disk(std::sqrt(area[v] / std::numbers::pi)));
  s.theta2 = static_cast<float>(tree.theta * tree.theta);
  s.size_limit = static_cast<float>(tree.size_limit / sigma_max);
  s.cutoff = tree.tail_fraction > 0 ? static_cast<float>(cutoff)
                                    : std::numeric_limits<float>::infinity();
  TreeBuilder(mesh, area, s.irradiance, width, s).build();
  return s;
}

BakeFile bake_subsurface(const Mesh& input, const BakeOptions& o, BakeStats* stats,
                         const BakeProgress& progress, const DipoleTreeOptions& tree) {
  check_subsurface_kind(o);
  const auto t0 = Clock::now();
  const Medium& medium = *o.material.medium;
  validate_medium(medium);
  const int passes = o.bounces + 2;  // direct, bounces, the gather
  const BakeProgress inner = progress ? BakeProgress([&](std::size_t done, std::size_t total,
                                                         int pass, int, std::uint64_t rays) {
    progress(done, total, pass, passes, rays);
  })
                                      : BakeProgress();

  // Pass 1: the irradiance transfer at the vertices.
  BakeOptions io = o;
  io.kind = TransferKind::Diffuse;
  io.exit_order = 0;
  io.material = Material();
  io.material.albedo = total_diffuse_reflectance(medium).cast<float>();
  io.irradiance = true;
  BakeStats irr_stats;
  BakeFile irr = bake(input, io, &irr_stats, inner);
  const int coeffs = static_cast<int>(irr.header.cols());
  const int in_channels = static_cast<int>(irr.header.channels);

  // Pass 2: the gather.
  const auto t_gather = Clock::now();
  const DipoleScene scene =
      make_dipole_scene(irr.mesh, medium, irr.transfer, in_channels, coeffs, tree);
  const std::size_t V = scene.vertices();
  // Every device of --device takes chunks from a shared counter on a thread of its own; each
  // vertex's result depends on the vertex alone, so the split does not change it.
  const std::vector<cl::DeviceInfo> infos = cl::select_devices(o.device);
  std::vector<float> ss(V * 3 * static_cast<std::size_t>(coeffs));
  std::atomic<std::size_t> next{0}, done{0};
  std::mutex report;
  parallel_for(
      infos.size(),
      [&](std::size_t d, unsigned) {
        cl::Device device(infos[d]);
        for (std::size_t b; (b = next.fetch_add(kGatherChunk)) < V;) {
          const std::size_t n = std::min(kGatherChunk, V - b);
          const std::vector<float> part = dipole_gather_device(device, scene, b, n);
          std::copy(part.begin(), part.end(),
                    ss.begin() + static_cast<std::ptrdiff_t>(b * 3 * static_cast<std::size_t>(coeffs)));
          const std::size_t finished = done += n;
          if (progress) {
            const std::lock_guard<std::mutex> lock(report);
            progress(finished, V, passes - 1, passes, irr_stats.rays);
          }
        }
      },
      static_cast<unsigned>(infos.size()));
  const double gather_s = std::chrono::duration<double>(Clock::now() - t_gather).count();

  const int channels = grey(medium) ? 1 : 3;
  BakeFile file;
  file.mesh = std::move(irr.mesh);
  file.header = irr.header;
  const std::size_t NC = static_cast<std::size_t>(coeffs);
  if (o.kind == TransferKind::Diffuse) {
    file.transfer.resize(V * channels * NC);
    for (std::size_t v = 0; v < V; ++v)
      for (int c = 0; c < channels; ++c)
        std::copy_n(ss.data() + (v * 3 + static_cast<std::size_t>(c)) * NC, NC,
                    file.transfer.data() + (v * channels + static_cast<std::size_t>(c)) * NC);
  } else {
    // The layer: its own exit matrices with unit albedo and no bounces, then the medium in row 0.
    BakeOptions lo = o;
    lo.material.medium.reset();
    lo.material.albedo = Eigen::Vector3f::Ones();
    lo.bounces = 0;
    BakeFile layer = bake(input, lo, nullptr, {});
    const std::size_t rows = layer.header.rows(), per = rows * NC;
    const float f0 = static_cast<float>(normal_fresnel_reflectance(medium.eta));
    const float ss_weight = static_cast<float>((1 - normal_fresnel_reflectance(medium.eta)) *
                                               std::sqrt(4 * std::numbers::pi));
    file.transfer.resize(V * channels * per);
    for (std::size_t v = 0; v < V; ++v)
      for (int c = 0; c < channels; ++c) {
        float* dst = file.transfer.data() + (v * channels + static_cast<std::size_t>(c)) * per;
        const float* m = layer.transfer.data() + v * per;  // one channel: unit albedo
        for (std::size_t i = 0; i < per; ++i) dst[i] = f0 * m[i];
        const float* t = ss.data() + (v * 3 + static_cast<std::size_t>(c)) * NC;
        for (std::size_t i = 0; i < NC; ++i) dst[i] = dst[i] + ss_weight * t[i];
      }
    file.header = layer.header;
    file.header.bounces = static_cast<std::uint32_t>(o.bounces);
  }
  file.header.kind = o.kind;
  file.header.channels = static_cast<std::uint32_t>(channels);
  file.header.material = to_string(o.material);
  nlohmann::json j = nlohmann::json::parse(file.header.options_json);
  j["material"] = file.header.material;
  j["kind"] = to_string(o.kind);
  j["exit_order"] = o.exit_order;
  j["bounces"] = o.bounces;
  j.erase("irradiance");
  const Eigen::Vector3d rd = total_diffuse_reflectance(medium);
  j["albedo"] = {float(rd[0]), float(rd[1]), float(rd[2])};
  j["subsurface"] = {{"theta", tree.theta},
                     {"size_limit", tree.size_limit},
                     {"tail_fraction", tree.tail_fraction},
                     {"total_diffuse_reflectance", {rd[0], rd[1], rd[2]}},
                     {"nodes", scene.nodes()}};
  file.header.options_json = j.dump();
  for (float x : file.transfer)
    if (!std::isfinite(x)) throw InternalError("subsurface bake: a transfer value is not finite");
  if (stats) {
    *stats = irr_stats;
    stats->seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    stats->integrate_seconds += gather_s;
  }
  return file;
}

double mean_edge_length(const Mesh& mesh) {
  double sum = 0;
  std::size_t n = 0;
  for (const auto& t : mesh.triangles)
    for (int i = 0; i < 3; ++i) {
      sum += (mesh.positions[t[i]] - mesh.positions[t[(i + 1) % 3]]).cast<double>().norm();
      ++n;
    }
  return n ? sum / double(n) : 0.0;
}

MediumScale classify_medium_scale(const Medium& medium, double mean_edge, double extent,
                                  std::string* message) {
  double r99 = 0, r50 = 0;
  for (int c = 0; c < 3; ++c) {
    const Dipole d = make_dipole(medium, c);
    r99 = std::max(r99, d.radius_holding(0.99));
    r50 = std::max(r50, d.radius_holding(0.5));
  }
  char buf[400];
  if (r99 < 0.5 * mean_edge) {
    std::snprintf(buf, sizeof buf,
                  "the medium's light leaves within %.3g of where it enters (99%% of its energy), "
                  "below half the mean edge (%.3g): it is effectively Lambert with albedo R_d",
                  r99, mean_edge);
    if (message) *message = buf;
    return MediumScale::BelowVertexSpacing;
  }
  if (r50 > extent) {
    std::snprintf(buf, sizeof buf,
                  "half the medium's light travels farther than %.3g, beyond the mesh's extent "
                  "(%.3g): the mesh is almost transparent to it (is --scale right?)",
                  r50, extent);
    if (message) *message = buf;
    return MediumScale::BeyondMesh;
  }
  if (message) message->clear();
  return MediumScale::Resolved;
}

}  // namespace prt

// prt bench subsurface MESH: the subsurface bake's cost against the Lambert bake of the same mesh
// and rays, over subdivided copies of the mesh, with the fitted growth exponent, and the
// hierarchy's error against the brute-force sum on sampled vertices (docs/subsurface.md).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "host/bake/bake.h"
#include "host/bake/subsurface.h"
#include "host/cl/dipole_kernel.h"
#include "host/cli/commands.h"
#include "host/core/error.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_io.h"
#include "host/mesh/mesh_subdivide.h"

namespace prt::cli {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Vertices the brute-force comparison samples (evenly strided): each costs a sum over every
// vertex.
constexpr std::size_t kErrorSampleVertices = 256;

// Least-squares slope of log y against log x.
double fitted_exponent(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double lx = std::log(x[i]), ly = std::log(y[i]);
    sx += lx;
    sy += ly;
    sxx += lx * lx;
    sxy += lx * ly;
  }
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

}  // namespace

void register_bench_subsurface(CLI::App& bench) {
  auto* cmd = bench.add_subcommand(
      "subsurface",
      "Subsurface bake time against the Lambert bake of the same rays, its growth with the "
      "vertex count, and the hierarchy's error against the brute-force sum");
  struct Opts {
    std::string mesh, material = "subsurface:marble", device;
    double scale = 1.0;
    int order = 5, rays = 256;
    std::vector<std::size_t> sizes{10000, 30000, 100000};
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("MESH", o->mesh, "Mesh file")->required();
  cmd->add_option("--material", o->material, "A subsurface material, as for prt bake")
      ->capture_default_str();
  cmd->add_option("--scale", o->scale, "Scene units per millimetre, as for prt bake")
      ->capture_default_str();
  cmd->add_option("--order", o->order, "SH order")->capture_default_str();
  cmd->add_option("--rays", o->rays, "Rays per vertex")->capture_default_str();
  cmd->add_option("--sizes", o->sizes,
                  "Vertex counts: the mesh subdivided (Loop) up to each, smallest first")
      ->capture_default_str();
  cmd->add_option("--device", o->device, "OpenCL device, as for prt bake");
  cmd->add_flag("--json", o->json, "Print one JSON document on stdout (the table goes to stderr)");
  cmd->callback([o] {
    JsonStdout out(o->json);
    nlohmann::json rows = nlohmann::json::array();
    BakeOptions bo;
    bo.order = o->order;
    bo.rays = o->rays;
    bo.device = o->device;
    bo.material = parse_material(o->material, Eigen::Vector3f::Ones(), o->scale);
    if (!bo.material.medium || bo.material.kind != Material::Kind::Lambert)
      throw InputError("--material", "needs a subsurface material without a layer");
    validate_bake_options(bo);
    if (o->sizes.empty() || !std::is_sorted(o->sizes.begin(), o->sizes.end()))
      throw InputError("--sizes", "needs at least one vertex count, smallest first");
    const Medium medium = *bo.material.medium;
    const Mesh input = load_mesh(o->mesh).mesh;
    BakeOptions irr = bo;
    irr.material = Material();
    irr.material.albedo = total_diffuse_reflectance(medium).cast<float>();
    irr.irradiance = true;
    cl::Device device(cl::select_devices(bo.device).front());
    std::printf("prt bench subsurface %s, %s, scale %g units/mm, order %d, %d rays, device %s\n",
                o->mesh.c_str(), o->material.c_str(), o->scale, bo.order, bo.rays,
                device.info().name.c_str());
    std::printf("| vertices | Lambert bake s | tree s | gather s | subsurface s | / Lambert | "
                "nodes | tree vs brute RMS | brute s (%zu vertices) |\n",
                kErrorSampleVertices);
    std::printf("|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    std::vector<double> vs, extra, total;
    for (std::size_t target : o->sizes) {
      Mesh mesh = target > input.positions.size()
                      ? subdivide_to(input, target, SubdivisionScheme::Loop)
                      : input;
      compute_frames(mesh);
      const auto t_bake = Clock::now();
      const BakeFile e = bake(mesh, irr);
      const double bake_s = since(t_bake);
      const auto t_tree = Clock::now();
      const DipoleScene s = make_dipole_scene(e.mesh, medium, e.transfer,
                                              static_cast<int>(e.header.channels),
                                              static_cast<int>(e.header.cols()));
      const double tree_s = since(t_tree);
      const auto t_gather = Clock::now();
      const std::vector<float> fast = dipole_gather_device(device, s, 0, s.vertices());
      const double gather_s = since(t_gather);
      DipoleTreeOptions brute;
      brute.theta = 0;
      brute.tail_fraction = 0;
      const DipoleScene b = make_dipole_scene(e.mesh, medium, e.transfer,
                                              static_cast<int>(e.header.channels),
                                              static_cast<int>(e.header.cols()), brute);
      const std::size_t V = s.vertices(), row = 3 * static_cast<std::size_t>(s.coeffs);
      const std::size_t stride = std::max<std::size_t>(1, V / kErrorSampleVertices);
      double e2 = 0, r2 = 0, brute_s = 0;
      for (std::size_t v = 0; v < V; v += stride) {
        const auto t_b = Clock::now();
        const std::vector<float> exact = dipole_gather_twin(b, v, 1);
        brute_s += since(t_b);
        for (std::size_t i = 0; i < row; ++i) {
          e2 += std::pow(double(fast[v * row + i]) - exact[i], 2);
          r2 += std::pow(double(exact[i]), 2);
        }
      }
      const double ss_s = bake_s + tree_s + gather_s;
      std::printf("| %zu | %.2f | %.2f | %.2f | %.2f | %.2f | %zu | %.2e | %.2f |\n", V, bake_s,
                  tree_s, gather_s, ss_s, ss_s / bake_s, s.nodes(), std::sqrt(e2 / r2), brute_s);
      std::fflush(stdout);
      rows.push_back({{"vertices", V},
                      {"lambert_seconds", bake_s},
                      {"tree_seconds", tree_s},
                      {"gather_seconds", gather_s},
                      {"subsurface_seconds", ss_s},
                      {"nodes", s.nodes()},
                      {"tree_vs_brute_relative_rms", std::sqrt(e2 / r2)},
                      {"brute_seconds_sampled", brute_s},
                      {"brute_sampled_vertices", (V + stride - 1) / stride}});
      vs.push_back(double(V));
      extra.push_back(tree_s + gather_s);
      total.push_back(ss_s);
    }
    nlohmann::json fit = nullptr;
    if (vs.size() >= 2) {
      std::printf("fitted exponent (time ~ V^k): subsurface bake %.3f, tree + gather %.3f\n",
                  fitted_exponent(vs, total), fitted_exponent(vs, extra));
      fit = {{"subsurface", fitted_exponent(vs, total)},
             {"tree_and_gather", fitted_exponent(vs, extra)}};
    }
    out.print({{"mesh", o->mesh},
               {"material", o->material},
               {"scale", o->scale},
               {"order", bo.order},
               {"rays", bo.rays},
               {"device", device.info().name},
               {"rows", rows},
               {"fitted_exponent", fit}});
  });
}

}  // namespace prt::cli

// prt bench tradeoff [MESH]: the speed/accuracy trade of every knob (docs/tradeoff.md). Each
// point bakes (and for the CPCA sweep compresses) the scene with one setting changed, then
// measures the end-to-end error of the PRT radiance at sample vertices against the independent
// reference integrator (host/bake/reference.h) under the same environment, material and bounces,
// split into its lighting, transfer and compression parts, under every environment asked for
// (the transfer does not depend on the light, so each bake is measured under all of them).
// Output: a CSV, PNG charts of time against error with the Pareto front marked (one set per
// environment), and a Markdown report naming the settings on the front.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <stdexcept>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "host/io/atomic_file.h"
#include "host/bake/bake.h"
#include "host/io/bake_file.h"
#include "host/core/brdf.h"
#include "host/pipeline/bake_auto.h"
#include "host/cli/commands.h"
#include "host/pipeline/measure.h"
#include "host/cli/render_options.h"
#include "host/cpca/cpca.h"
#include "host/io/cpca_file.h"
#include "host/core/error.h"
#include "host/mesh/mesh.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"
#include "host/mesh/mesh_io.h"
#include "host/mesh/mesh_subdivide.h"
#include "host/io/plot.h"
#include "host/bake/reference.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"
#include "host/lighting/environment.h"
#include "render/gl/gl_context.h"
#include "render/gl/gl_renderer.h"
#include "render/gl/scene.h"
#include "render/cpu/shading.h"

namespace prt::cli {

using namespace prt::pipeline;  // the planners and the measurement (host/pipeline)
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// One point's error under one environment, and its parts (as `prt reference` splits it):
// lighting = |reference under the SH lighting - reference|, transfer = |uncompressed PRT -
// reference under the SH lighting|, compression = |CPCA - uncompressed PRT| (-1: a bake, no
// compression).
struct Parts {
  double error = 0, lighting = 0, transfer = 0, compression = -1;
};

// What a point's error under one environment is computed from once its reference is made: the
// PRT radiance at the sample vertices (raw: the uncompressed transfer; rec: the CPCA
// reconstruction, empty for a bake) under the PRT side's lighting, and what the reference needs.
struct Pending {
  std::size_t env = 0;
  Material material;
  int bounces = 0;
  bool glossy = false;
  lighting::Lighting lighting;
  std::string light_key;  // order and window: the lighting's name within its reference
  std::vector<Eigen::Vector3d> raw, rec;
};

struct Point {
  std::string sweep, setting;  // e.g. "diffuse rays", "rays=256"
  double bake_s = 0, compress_s = 0, constants_ms = 0;
  double frame_ms = -1;          // multi-pass frame at 640 x 360 (CPCA points with a display;
                                 // -1: not measured)
  std::vector<Pending> pending;  // one per environment, until the references are made
  std::vector<Parts> parts;      // end-to-end, against the reference: one per environment
  double floats = 0;             // per-vertex floats stored (transfer or CPCA)
  std::uint64_t rays = 0;
};

// One environment of the run: its label in tables and file names, the renderer's and the
// reference's view of it.
struct Light {
  std::string label;
  lighting::Environment env;
  Environment reference;
};

std::string csv_line(const Point& p, std::size_t e, const std::string& label) {
  const Parts& q = p.parts[e];
  char buf[640];
  std::snprintf(buf, sizeof buf, "%s,%s,%s,%.6f,%.6f,%.6f,%.6f,%.6e,%.6e,%.6e,%.6e,%.3f,%llu\n",
                p.sweep.c_str(), p.setting.c_str(), label.c_str(), p.bake_s, p.compress_s,
                p.constants_ms, p.frame_ms, q.error, q.lighting, q.transfer, q.compression,
                p.floats, static_cast<unsigned long long>(p.rays));
  return buf;
}

// "sky" for the built-in sky, else the map's file stem; a repeated label gets "-2", "-3"...
std::vector<Light> load_lights(const std::vector<std::string>& names, char up) {
  std::vector<Light> out;
  for (const std::string& name : names.empty() ? std::vector<std::string>{"sky"} : names) {
    Light l;
    const bool sky = name == "sky" || name == "builtin";
    l.env = sky ? lighting::builtin_environment() : lighting::load_environment(name);
    l.label = sky ? "sky" : std::filesystem::path(name).stem().string();
    const std::string base = l.label;
    for (int k = 2;
         std::any_of(out.begin(), out.end(), [&](const Light& o) { return o.label == l.label; });
         ++k)
      l.label = base + "-" + std::to_string(k);
    l.reference = reference_environment(l.env, up);
    out.push_back(std::move(l));
  }
  return out;
}

// The options of `prt bench tradeoff`.
struct TradeoffOptions {
  std::string mesh, out_dir = "out/tradeoff", device, sweeps, up = "z";
  std::vector<std::string> envs;
  std::size_t subdivide_to = 4000, vertices = 96, reference_samples = 262144;
  bool quick = false, json = false;
  std::uint64_t seed = 1;
};

// The sweeps to run: a sweep's key is its name with '-' for spaces.
const std::vector<std::string> kSweepKeys = {
    "diffuse-rays",       "diffuse-order", "diffuse-bounces", "diffuse-accumulate",
    "diffuse-per-vertex", "glossy-order",  "glossy-rays",     "glossy-projection",
    "glossy-accumulate",  "cpca",          "window"};

std::vector<std::string> parse_sweeps(const std::string& list) {
  std::vector<std::string> wanted;
  for (std::stringstream ss(list); ss.good();) {
    std::string k;
    std::getline(ss, k, ',');
    if (k.empty()) continue;
    if (std::find(kSweepKeys.begin(), kSweepKeys.end(), k) == kSweepKeys.end())
      throw InputError("--sweeps", "unknown sweep '" + k + "'");
    wanted.push_back(k);
  }
  return wanted;
}

// One family of points in the report: a chart per environment and its table rows.
struct Family {
  std::string name, title, x_label;
  bool cpca;
  bool chart = true;  // the window family's points share their bakes' times: a table only
};

// One run of the benchmark: the scene and its sample vertices, then the sweeps (each point
// baked and its PRT radiance recorded), then the references and every point's parts, then the
// CSV, charts and report.
class Tradeoff {
 public:
  explicit Tradeoff(const TradeoffOptions& o);
  void run_sweeps();
  void measure_references();
  void write_outputs() const;

 private:
  bool want(std::string sweep) const {
    std::replace(sweep.begin(), sweep.end(), ' ', '-');
    return wanted_.empty() || std::find(wanted_.begin(), wanted_.end(), sweep) != wanted_.end();
  }
  std::vector<Pending> record(const BakeFile& file, const Material& m, sh::Window window) const;
  // `uncompressed` (record's result for `file`) with the radiance of `model`'s reconstruction.
  std::vector<Pending> reconstructed(const BakeFile& file, const cpca::Model& model,
                                     std::vector<Pending> uncompressed) const;
  void measure(const std::string& sweep, const std::string& setting, BakeOptions bo,
               BakeFile* keep = nullptr, double plan_s = 0, std::uint64_t plan_rays = 0);
  void diffuse_sweeps();
  void glossy_sweeps();
  void cpca_sweep(const BakeFile& base);
  void window_sweep();
  std::string report_intro() const;
  std::string family_rows(const Family& f, nlohmann::json& json_points) const;
  std::string parts_tables() const;
  std::string window_table() const;

  const TradeoffOptions& o_;
  char up_;
  std::string source_;
  Mesh mesh_;
  std::vector<Light> lights_;
  std::size_t n_env_ = 0;
  std::string env_names_;
  std::vector<std::string> wanted_;
  Samples diffuse_samples_, glossy_samples_;
  BakeOptions d_, g_;  // the diffuse and glossy sweeps' base settings
  std::vector<Point> points_;
  std::map<std::string, double> ref_noise_;  // relative standard error, per env/material/bounces
  double reference_seconds_ = 0;
};

Tradeoff::Tradeoff(const TradeoffOptions& o) : o_(o) {
  if (o.vertices < 1) throw InputError("--vertices", "must be at least 1");
  if (o.reference_samples < 1) throw InputError("--reference-samples", "must be at least 1");
  up_ = parse_up(o.up);
  source_ = o.mesh.empty() ? default_mesh_path() : o.mesh;
  if (source_.empty()) {
    mesh_ = make_mesh("plane_occluder");
    source_ = "generated:plane_occluder";
  } else {
    mesh_ = load_mesh(source_).mesh;
  }
  if (o.subdivide_to > mesh_.positions.size())
    mesh_ = subdivide_to(mesh_, o.subdivide_to, SubdivisionScheme::Loop);
  compute_frames(mesh_);
  lights_ = load_lights(o.envs, up_);
  n_env_ = lights_.size();
  std::filesystem::create_directories(o.out_dir);
  for (const Light& l : lights_) env_names_ += (env_names_.empty() ? "" : ", ") + l.label;
  std::fprintf(stderr, "tradeoff: %s, %zu vertices, %zu triangles, environments %s\n",
               source_.c_str(), mesh_.positions.size(), mesh_.triangles.size(), env_names_.c_str());
  diffuse_samples_ = pick_samples(mesh_, o.vertices, false, o.seed, up_);
  glossy_samples_ = pick_samples(mesh_, o.vertices, true, o.seed + 1, up_);
  wanted_ = parse_sweeps(o.sweeps);

  const Eigen::Vector3f albedo(0.8f, 0.8f, 0.8f);
  d_.up = up_;
  d_.kind = TransferKind::Diffuse;
  d_.material = parse_material("lambert", albedo);
  d_.order = 5;
  d_.rays = 1024;
  g_.up = up_;
  g_.kind = TransferKind::Exit;
  g_.material = parse_material("phong:16", albedo);
  g_.order = o.quick ? 3 : 5;
  g_.rays = o.quick ? 256 : 1024;
}

// A bake's uncompressed PRT radiance at the sample vertices under every environment, with a
// window on the PRT side's lighting (the reference keeps the full environment), measured once
// the references are made (measure_references).
std::vector<Pending> Tradeoff::record(const BakeFile& file, const Material& m,
                                      sh::Window window) const {
  const bool glossy = file.header.kind == TransferKind::Exit;
  const Samples& s = glossy ? glossy_samples_ : diffuse_samples_;
  const int order = static_cast<int>(file.header.light_order);
  const std::size_t dims = cpca_point_dims(file.header);
  std::vector<Pending> out;
  for (std::size_t e = 0; e < n_env_; ++e) {
    Pending q;
    q.env = e;
    q.material = m;
    q.bounces = static_cast<int>(file.header.bounces);
    q.glossy = glossy;
    q.lighting = lighting::scene_lighting(lights_[e].env, order, up_, window);
    q.light_key = std::to_string(order) + " " + sh::to_string(window);
    for (std::size_t i = 0; i < s.vertices.size(); ++i) {
      const std::uint32_t v = s.vertices[i];
      q.raw.push_back(prt_radiance(file.header, file.mesh, v, &file.transfer[v * dims], s.views[i],
                                   q.lighting));
    }
    out.push_back(std::move(q));
  }
  return out;
}

std::vector<Pending> Tradeoff::reconstructed(const BakeFile& file, const cpca::Model& model,
                                             std::vector<Pending> uncompressed) const {
  const bool glossy = file.header.kind == TransferKind::Exit;
  const Samples& s = glossy ? glossy_samples_ : diffuse_samples_;
  std::vector<float> x(cpca_point_dims(file.header));
  for (Pending& q : uncompressed)
    for (std::size_t i = 0; i < s.vertices.size(); ++i) {
      const std::uint32_t v = s.vertices[i];
      cpca::reconstruct(model, v, x.data());
      q.rec.push_back(prt_radiance(file.header, file.mesh, v, x.data(), s.views[i], q.lighting));
    }
  return uncompressed;
}

// Bakes one point (when its sweep is wanted) and records it; `keep` receives the bake.
void Tradeoff::measure(const std::string& sweep, const std::string& setting, BakeOptions bo,
                       BakeFile* keep, double plan_s, std::uint64_t plan_rays) {
  if (!want(sweep)) return;
  bo.device = o_.device;
  bo.seed = o_.seed;
  bo.up = up_;
  BakeStats st;
  BakeFile file = bake(mesh_, bo, &st);
  const std::size_t dims = cpca_point_dims(file.header);
  Point p;
  p.sweep = sweep;
  p.setting = setting;
  p.bake_s = st.seconds + plan_s;  // a per-vertex plan's pilot counts
  p.rays = st.rays + plan_rays;
  p.pending = record(file, bo.material, sh::Window::None);
  p.floats = static_cast<double>(dims);
  std::fprintf(stderr, "tradeoff: %-16s %-14s bake %.2f s\n", sweep.c_str(), setting.c_str(),
               p.bake_s);
  points_.push_back(p);
  if (keep) *keep = std::move(file);
}

void Tradeoff::diffuse_sweeps() {
  const bool quick = o_.quick;
  const BakeOptions& d = d_;
  for (int rays :
       quick ? std::vector<int>{64, 256} : std::vector<int>{64, 256, 1024, 4096, 16384}) {
    BakeOptions b = d;
    b.rays = rays;
    measure("diffuse rays", "rays=" + std::to_string(rays), b);
  }
  for (int order : quick ? std::vector<int>{2, 3} : std::vector<int>{2, 3, 4, 5, 6, 8, 10}) {
    BakeOptions b = d;
    b.order = order;
    measure("diffuse order", "order=" + std::to_string(order), b);
  }
  for (int bounces : quick ? std::vector<int>{0, 1} : std::vector<int>{0, 1, 2, 3}) {
    BakeOptions b = d;
    b.bounces = bounces;
    measure("diffuse bounces", "bounces=" + std::to_string(bounces), b);
  }
  // Accumulation: the same bakes with the sums over rays in float and in double.
  for (int rays : quick ? std::vector<int>{256} : std::vector<int>{1024, 16384})
    for (Accumulation acc : {Accumulation::Float, Accumulation::Double}) {
      BakeOptions b = d;
      b.rays = rays;
      b.accumulate = acc;
      measure("diffuse accumulate",
              "rays=" + std::to_string(rays) + " " + std::string(to_string(acc)), b);
    }
  // Rays per vertex: --auto's per-vertex counts (host/pipeline/bake_auto.h) for a range of
  // targets, the plan's pilot included in time and rays, at the sweep's order and bounces;
  // against the uniform counts of "diffuse rays".
  for (double target : !want("diffuse per-vertex") ? std::vector<double>{}
                       : quick                     ? std::vector<double>{0.02}
                                                   : std::vector<double>{0.04, 0.02, 0.01, 0.005}) {
    const auto t0 = Clock::now();
    AutoPlan plan = plan_auto_bake(mesh_, d, target, lights_.front().env);
    const double plan_s = seconds_since(t0);
    if (plan.options.vertex_rays.empty()) {
      std::fprintf(stderr, "tradeoff: diffuse per-vertex: E=%g keeps one count (%s)\n", target,
                   plan.choices.back().reason.c_str());
      continue;
    }
    double mean = 0;
    for (int r : plan.options.vertex_rays) mean += r;
    mean /= static_cast<double>(plan.options.vertex_rays.size());
    BakeOptions b = d;
    b.vertex_rays = std::move(plan.options.vertex_rays);
    char setting[64];
    std::snprintf(setting, sizeof setting, "E=%g mean=%.0f", target, mean);
    measure("diffuse per-vertex", setting, b, nullptr, plan_s, plan.pilot_rays);
  }
}

void Tradeoff::glossy_sweeps() {
  const bool quick = o_.quick;
  const BakeOptions& g = g_;
  for (int order : quick ? std::vector<int>{2, 3} : std::vector<int>{2, 3, 4, 5, 6}) {
    BakeOptions b = g;
    b.order = order;
    measure("glossy order", "order=" + std::to_string(order), b);
  }
  for (int rays : quick ? std::vector<int>{64, 256} : std::vector<int>{256, 1024, 4096}) {
    BakeOptions b = g;
    b.rays = rays;
    measure("glossy rays", "rays=" + std::to_string(rays), b);
  }
  for (Projection pr :
       {Projection::LeastSquares, Projection::Plain, Projection::Odd, Projection::Even}) {
    BakeOptions b = g;
    b.projection = pr;
    measure("glossy projection", std::string("projection=") + to_string(pr), b);
  }
  for (Accumulation acc : {Accumulation::Float, Accumulation::Double}) {
    BakeOptions b = g;
    b.accumulate = acc;
    measure("glossy accumulate",
            "rays=" + std::to_string(g.rays) + " " + std::string(to_string(acc)), b);
  }
}

// CPCA on the glossy bake: compress time, per-frame constants and error, each against the same
// reference (the bake's own error included: the uncompressed point is the floor).
void Tradeoff::cpca_sweep(const BakeFile& base) {
  const lighting::Environment& env = lights_.front().env;
  const double base_bake_s = points_.back().bake_s;
  const std::vector<Pending> base_pending = points_.back().pending;  // the uncompressed radiance
  const lighting::Lighting l =
      lighting::scene_lighting(env, static_cast<int>(base.header.light_order), up_);
  std::vector<std::pair<std::size_t, int>> grid =
      o_.quick ? std::vector<std::pair<std::size_t, int>>{{4, 1}, {16, 2}}
               : std::vector<std::pair<std::size_t, int>>{{16, 4},  {64, 4},  {256, 0},  {256, 2},
                                                          {256, 4}, {256, 8}, {256, 16}, {1024, 8}};
  // Frame time needs a GL context: a hidden window when there is a display (under xvfb-run
  // without a screen); without one the points record the CPU constants only.
  std::unique_ptr<gl::Context> context;
  try {
    context = open_hidden_context(640, 360);
  } catch (const InputError& e) {
    std::fprintf(stderr, "tradeoff: no frame times (%s)\n", cli_message(e).c_str());
  }
  for (const auto& [clusters, pca] : grid) {
    if (clusters > base.mesh.positions.size()) continue;
    cpca::Options co;
    co.clusters = clusters;
    co.pca = pca;
    co.seed = o_.seed;
    cpca::Stats cs;
    const auto t0 = Clock::now();
    const cpca::Model model = compress_bake(base, co, &cs);
    const double compress_s = seconds_since(t0);
    const CpcaFile cf = make_cpca_file(base, model, cs, co, false);
    std::vector<double> runs;
    for (int r = 0; r < 25; ++r) {
      const auto t1 = Clock::now();
      const render::ClusterConstants cc = render::compute_constants(cf, l);
      runs.push_back(seconds_since(t1) * 1e3);
      if (cc.values.empty() && model.clusters > 0) throw InternalError("no constants");
    }
    std::sort(runs.begin(), runs.end());
    Point p;
    p.sweep = "cpca";
    p.setting = "m_c=" + std::to_string(model.clusters) + " n'=" + std::to_string(pca);
    p.bake_s = base_bake_s;
    p.compress_s = compress_s;
    p.constants_ms = runs[runs.size() / 2];
    if (context && pca <= gl::kMaxRendererPca &&
        static_cast<int>(base.header.exit_order) <= gl::kMaxExitOrder) {
      gl::Scene scene(cf, env, up_);
      gl::FrameSettings fs;
      std::vector<double> frames;
      for (int r = 0; r < 6; ++r) {
        gl::FrameStats st;
        scene.render_image(fs, 640, 360, &st);
        if (r > 0) frames.push_back(st.frame_ms);  // the first frame warms up
      }
      std::sort(frames.begin(), frames.end());
      p.frame_ms = frames[frames.size() / 2];
    }
    p.pending = reconstructed(base, model, base_pending);
    p.floats = cpca::storage_floats(model) / static_cast<double>(base.mesh.positions.size());
    std::fprintf(stderr,
                 "tradeoff: %-16s %-14s compress %.2f s, constants %.3f ms, frame "
                 "%.1f ms\n",
                 p.sweep.c_str(), p.setting.c_str(), p.compress_s, p.constants_ms, p.frame_ms);
    points_.push_back(p);
  }
}

// Lighting window: one diffuse and one glossy bake (the sweeps' base settings), each measured
// with the PRT side's lighting unwindowed and windowed (host/core/sh_projection.h), the
// reference unchanged: the error difference is the window's own cost (or gain) at the bake.
void Tradeoff::window_sweep() {
  for (const BakeOptions* base_options : {&d_, &g_}) {
    BakeOptions b = *base_options;
    b.device = o_.device;
    b.seed = o_.seed;
    BakeStats st;
    const BakeFile file = bake(mesh_, b, &st);
    const std::string bake_name = std::string(b.kind == TransferKind::Exit ? "glossy" : "diffuse") +
                                  " order=" + std::to_string(b.order);
    for (sh::Window w : {sh::Window::None, sh::Window::Hanning, sh::Window::Lanczos}) {
      Point p;
      p.sweep = "window";
      p.setting = bake_name + " " + sh::to_string(w);
      p.bake_s = st.seconds;
      p.rays = st.rays;
      p.pending = record(file, b.material, w);
      p.floats = static_cast<double>(cpca_point_dims(file.header));
      std::fprintf(stderr, "tradeoff: %-16s %-14s bake %.2f s\n", p.sweep.c_str(),
                   p.setting.c_str(), p.bake_s);
      points_.push_back(p);
    }
  }
}

void Tradeoff::run_sweeps() {
  diffuse_sweeps();
  glossy_sweeps();
  BakeFile base;
  measure("cpca", "uncompressed", g_, &base);
  if (want("cpca")) cpca_sweep(base);
  if (want("window")) window_sweep();
}

// References, one trace per (environment, material, bounces), made after the sweeps: the full
// environment and every SH lighting the PRT side used under it along the same paths
// (reference_radiance_set), so the lighting part of each point is measured with common random
// numbers and every order's total shares one full reference. Then every point's parts.
void Tradeoff::measure_references() {
  struct Group {
    const Pending* first = nullptr;  // material, bounces, environment
    std::vector<std::string> light_keys;
    std::vector<Environment> sh_lights;
    ReferenceSet set;
  };
  std::map<std::string, Group> groups;
  auto group_key = [&](const Pending& q) {
    return lights_[q.env].label + ": " + to_string(q.material) + "/" + std::to_string(q.bounces);
  };
  for (const Point& p : points_)
    for (const Pending& q : p.pending) {
      Group& gr = groups[group_key(q)];
      if (!gr.first) gr.first = &q;
      if (std::find(gr.light_keys.begin(), gr.light_keys.end(), q.light_key) ==
          gr.light_keys.end()) {
        gr.light_keys.push_back(q.light_key);
        gr.sh_lights.push_back(lighting_environment(q.lighting));
      }
    }
  for (auto& [key, gr] : groups) {
    const Pending& q = *gr.first;
    // The sweeps bake with shadows.
    const ReferenceOptions ro = scene_reference_options(
        q.material, q.bounces, true, o_.reference_samples, o_.seed + kReferencePathSeedOffset);
    const Samples& s = q.glossy ? glossy_samples_ : diffuse_samples_;
    gr.set = reference_radiance_set(mesh_, s.vertices, s.views, lights_[q.env].reference,
                                    gr.sh_lights, ro);
    reference_seconds_ += gr.set.first.seconds;
    ref_noise_[key] = relative_noise(gr.set.first);
    std::fprintf(stderr,
                 "tradeoff: reference %s (%zu SH lightings), %zu paths x %zu samples in %.2f "
                 "s, relative standard error %.2e\n",
                 key.c_str(), gr.sh_lights.size(), o_.reference_samples,
                 gr.set.first.radiance.size(), gr.set.first.seconds, ref_noise_[key]);
  }
  for (Point& p : points_) {
    for (const Pending& q : p.pending) {
      const Group& gr = groups.at(group_key(q));
      const std::size_t j = static_cast<std::size_t>(
          std::find(gr.light_keys.begin(), gr.light_keys.end(), q.light_key) -
          gr.light_keys.begin());
      const std::vector<Eigen::Vector3d>& full = gr.set.first.radiance;
      const std::vector<Eigen::Vector3d>& band = gr.set.others[j].radiance;
      Parts pt;
      pt.error = relative_rms(q.rec.empty() ? q.raw : q.rec, full);
      pt.lighting = relative_rms(band, full);
      pt.transfer = relative_rms(q.raw, band);
      if (!q.rec.empty()) pt.compression = relative_rms(q.rec, q.raw);
      p.parts.push_back(pt);
    }
    std::fprintf(stderr, "tradeoff: %-16s %-14s error %.3e (%s)\n", p.sweep.c_str(),
                 p.setting.c_str(), p.parts[0].error, lights_[0].label.c_str());
  }
}

std::string Tradeoff::report_intro() const {
  std::string md = "# Speed against accuracy: `prt bench tradeoff`\n\n";
  md += "Scene: " + source_ + " (" + std::to_string(mesh_.positions.size()) + " vertices), " +
        "environments: " + env_names_ + " (up " + std::string(1, up_) +
        "). Error: relative RMS exit radiance at " + std::to_string(o_.vertices) +
        " sample vertices against the reference integrator (" +
        std::to_string(o_.reference_samples) + " paths each; " +
        std::to_string(static_cast<int>(reference_seconds_)) + " s in all).\n\n";
  md +=
      "The reference's own Monte Carlo error (relative standard error over the samples) "
      "is the floor below which differences are not resolved:";
  for (const auto& [key, noise] : ref_noise_) {
    char buf[160];
    std::snprintf(buf, sizeof buf, " %s %.1e;", key.c_str(), noise);
    md += buf;
  }
  md +=
      "\n\nThe Pareto column marks, within each chart (diffuse bakes, glossy bakes, CPCA), "
      "the points that no other point beats in both time and error";
  md += n_env_ > 1 ? ", and under which environments.\n\n" : ".\n\n";
  md += "frame ms: one multi-pass frame of the CPCA file at 640 x 360 (render/gl/scene.h) under " +
        lights_[0].label +
        ", median of 5, where a display was available; - where not "
        "measured.\n\n";
  md += "| sweep | setting | bake s | compress s | constants ms | frame ms |";
  std::string rule = "|---|---|---:|---:|---:|---:|";
  for (const Light& l : lights_) {
    md += n_env_ > 1 ? " error, " + l.label + " |" : std::string(" error |");
    rule += "---:|";
  }
  md += " Pareto |\n" + rule + "---|\n";
  return md;
}

// One family's charts (tradeoff_FAMILY.png for the first environment, tradeoff_FAMILY_LABEL.png
// for the others: x = time, y = error, a series per sweep, and the Pareto front), its rows of
// the main table (returned) and its points in `json_points`.
std::string Tradeoff::family_rows(const Family& f, nlohmann::json& json_points) const {
  std::vector<std::size_t> idx;
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const Point& p = points_[i];
    const bool in =
        f.cpca ? p.sweep == "cpca" && p.setting != "uncompressed" : p.sweep.rfind(f.name, 0) == 0;
    if (in) idx.push_back(i);
  }
  // on_front[k][e]: point idx[k] is on environment e's front.
  std::vector<std::vector<bool>> on_front(idx.size(), std::vector<bool>(n_env_, false));
  for (std::size_t e = 0; e < n_env_ && f.chart; ++e) {
    plot::Chart chart;
    chart.title = f.title + (n_env_ > 1 ? " (" + lights_[e].label + ")" : std::string());
    chart.x_label = f.x_label;
    chart.y_label = "relative RMS error";
    chart.log_x = chart.log_y = true;
    std::map<std::string, plot::Series> by_sweep;
    std::vector<double> xs, ys;
    for (std::size_t i : idx) {
      const Point& p = points_[i];
      xs.push_back(f.cpca ? p.compress_s : p.bake_s);
      ys.push_back(p.parts[e].error);
      plot::Series& s = by_sweep[p.sweep];
      s.label = p.sweep;
      s.lines = false;
      s.x.push_back(xs.back());
      s.y.push_back(ys.back());
    }
    plot::Series fs;
    fs.label = "Pareto front";
    fs.marker = plot::Marker::None;
    fs.colour = {0, 0, 0};
    for (std::size_t k : plot::pareto_front(xs, ys)) {
      on_front[k][e] = true;
      fs.x.push_back(xs[k]);
      fs.y.push_back(ys[k]);
    }
    for (auto& [name, s] : by_sweep) chart.series.push_back(s);
    chart.series.push_back(fs);
    const std::string suffix = e == 0 ? "" : "_" + lights_[e].label;
    plot::write_png(
        (std::filesystem::path(o_.out_dir) / ("tradeoff_" + f.name + suffix + ".png")).string(),
        chart);
  }
  std::string md;
  for (std::size_t k = 0; k < idx.size(); ++k) {
    const Point& p = points_[idx[k]];
    char row[512], frame[32] = "-";
    if (p.frame_ms >= 0) std::snprintf(frame, sizeof frame, "%.1f", p.frame_ms);
    std::snprintf(row, sizeof row, "| %s | %s | %.2f | %.2f | %.3f | %s |", p.sweep.c_str(),
                  p.setting.c_str(), p.bake_s, p.compress_s, p.constants_ms, frame);
    md += row;
    std::string front;
    nlohmann::json per_env = nlohmann::json::object();
    for (std::size_t e = 0; e < n_env_; ++e) {
      const Parts& pe = p.parts[e];
      char cell[32];
      std::snprintf(cell, sizeof cell, " %.3e |", pe.error);
      md += cell;
      if (on_front[k][e]) front += (front.empty() ? "" : ", ") + lights_[e].label;
      per_env[lights_[e].label] = {
          {"relative_error", pe.error},
          {"lighting", pe.lighting},
          {"transfer", pe.transfer},
          {"compression",
           pe.compression >= 0 ? nlohmann::json(pe.compression) : nlohmann::json(nullptr)},
          {"pareto", static_cast<bool>(on_front[k][e])}};
    }
    md += front.empty() ? " |\n"
          : n_env_ > 1  ? " **on the front**: " + front + " |\n"
                        : std::string(" **on the front** |\n");
    json_points.push_back(
        {{"sweep", p.sweep},
         {"setting", p.setting},
         {"bake_seconds", p.bake_s},
         {"compress_seconds", p.compress_s},
         {"constants_ms", p.constants_ms},
         {"frame_ms", p.frame_ms >= 0 ? nlohmann::json(p.frame_ms) : nlohmann::json(nullptr)},
         {"relative_error", p.parts[0].error},
         {"floats_per_vertex", p.floats},
         {"rays", p.rays},
         {"pareto", static_cast<bool>(on_front[k][0])},
         {"environments", per_env}});
  }
  return md;
}

// The uncompressed floor of the CPCA sweep, then the split of every point's error, one table
// per environment.
std::string Tradeoff::parts_tables() const {
  std::string md;
  for (const Point& p : points_)
    if (p.sweep == "cpca" && p.setting == "uncompressed") {
      md += "\nThe glossy bake the CPCA sweep compresses has error";
      for (std::size_t e = 0; e < n_env_; ++e) {
        char cell[96];
        std::snprintf(cell, sizeof cell, "%s %.3e%s", e ? "," : "", p.parts[e].error,
                      n_env_ > 1 ? (" (" + lights_[e].label + ")").c_str() : "");
        md += cell;
      }
      md += " uncompressed: the floor of every CPCA point.\n";
    }
  for (std::size_t e = 0; e < n_env_; ++e) {
    md += "\nThe error's parts under " + lights_[e].label +
          " (lighting: the reference under the SH lighting against the full one; transfer: "
          "the uncompressed PRT against the reference under the SH lighting; compression: "
          "CPCA against the uncompressed PRT):\n\n"
          "| sweep | setting | total | lighting | transfer | compression |\n"
          "|---|---|---:|---:|---:|---:|\n";
    for (const Point& p : points_) {
      const Parts& pe = p.parts[e];
      char row[320], comp[32] = "-";
      if (pe.compression >= 0) std::snprintf(comp, sizeof comp, "%.3e", pe.compression);
      std::snprintf(row, sizeof row, "| %s | %s | %.3e | %.3e | %.3e | %s |\n", p.sweep.c_str(),
                    p.setting.c_str(), pe.error, pe.lighting, pe.transfer, comp);
      md += row;
    }
  }
  return md;
}

// The window sweep as one row per bake and environment, one error column per window.
std::string Tradeoff::window_table() const {
  std::map<std::pair<std::string, std::size_t>, std::map<std::string, double>> window_errors;
  for (const Point& p : points_)
    if (p.sweep == "window") {
      const std::size_t cut = p.setting.rfind(' ');
      for (std::size_t e = 0; e < n_env_; ++e)
        window_errors[{p.setting.substr(0, cut), e}][p.setting.substr(cut + 1)] = p.parts[e].error;
    }
  if (window_errors.empty()) return "";
  std::string md =
      "\nLighting window (the same bake measured with the PRT side's lighting windowed; "
      "the reference keeps the full environment):\n\n"
      "| bake | environment | error, none | error, hanning | error, lanczos |\n"
      "|---|---|---:|---:|---:|\n";
  for (const auto& [bake_env, errors] : window_errors) {
    char row[256];
    std::snprintf(row, sizeof row, "| %s | %s | %.3e | %.3e | %.3e |\n", bake_env.first.c_str(),
                  lights_[bake_env.second].label.c_str(), errors.at("none"), errors.at("hanning"),
                  errors.at("lanczos"));
    md += row;
  }
  return md;
}

// The CSV (one row per point and environment), the charts, the report, and with --json every
// point on stdout.
void Tradeoff::write_outputs() const {
  std::string csv =
      "sweep,setting,environment,bake_seconds,compress_seconds,constants_ms,"
      "frame_ms,relative_error,lighting,transfer,compression,floats_per_vertex,"
      "rays\n";
  for (const Point& p : points_)
    for (std::size_t e = 0; e < n_env_; ++e) csv += csv_line(p, e, lights_[e].label);
  const std::string csv_path = (std::filesystem::path(o_.out_dir) / "tradeoff.csv").string();
  write_file_atomically(csv_path, csv.data(), csv.size());

  const Family families[] = {
      {"diffuse", "Diffuse: bake time against error", "bake seconds", false},
      {"glossy", "Glossy (Phong 16): bake time against error", "bake seconds", false},
      {"cpca", "CPCA of the glossy bake: compress time against error", "compress seconds", true},
      {"window", "lighting::Lighting window at the same bakes", "bake seconds", false, false}};
  std::string md = report_intro();
  nlohmann::json json_points = nlohmann::json::array();
  for (const Family& f : families) md += family_rows(f, json_points);
  md += parts_tables();
  md += window_table();
  md += "\nCharts: tradeoff_diffuse.png, tradeoff_glossy.png, tradeoff_cpca.png";
  if (n_env_ > 1) md += " (" + lights_[0].label + "; the others with _LABEL before .png)";
  md += "; data: tradeoff.csv.\n";
  write_file_atomically((std::filesystem::path(o_.out_dir) / "tradeoff.md").string(), md.data(),
                        md.size());
  std::fprintf(stderr, "tradeoff: wrote %s/{tradeoff.csv,tradeoff.md,tradeoff_*.png}\n",
               o_.out_dir.c_str());
  nlohmann::json labels = nlohmann::json::array();
  for (const Light& l : lights_) labels.push_back(l.label);
  if (o_.json)
    print_json({{"points", json_points},
                {"environments", labels},
                {"reference_seconds", reference_seconds_}});
}

}  // namespace

void register_bench_tradeoff(CLI::App& bench) {
  auto* cmd = bench.add_subcommand(
      "tradeoff",
      "Time against end-to-end error (against an independent reference "
      "integrator) for rays, SH order, bounces, projection, clusters, PCA "
      "vectors and the lighting window: CSV, PNG charts with the Pareto front, "
      "Markdown report");
  auto o = std::make_shared<TradeoffOptions>();
  cmd->add_option("MESH", o->mesh, "Mesh (default: the built-in scene, the bunny when fetched)");
  cmd->add_option("--env", o->envs,
                  "Environments to measure under, repeated or comma-separated: "
                  "equirect EXR or .hdr maps, and `sky` for the built-in sky "
                  "(default: sky); every bake is measured under each")
      ->delimiter(',');
  cmd->add_option("--subdivide-to", o->subdivide_to, "Vertex count to subdivide up to")
      ->capture_default_str();
  cmd->add_option("--vertices", o->vertices, "Sample vertices where the error is measured")
      ->capture_default_str();
  cmd->add_option("--reference-samples", o->reference_samples,
                  "Reference paths per sample vertex and view")
      ->capture_default_str();
  cmd->add_option("--out-dir", o->out_dir, "Where the CSV, charts and report go")
      ->capture_default_str();
  cmd->add_option("--device", o->device, "OpenCL device of the bakes (as prt bake)");
  cmd->add_option("--up", o->up,
                  "The mesh's up axis (x, y or z): recorded in the bakes, and "
                  "the environment's +z is turned onto it for every measurement")
      ->capture_default_str();
  cmd->add_option("--seed", o->seed, "Seed of the sample choice, bakes and reference")
      ->capture_default_str();
  cmd->add_flag("--quick", o->quick, "A few points per sweep (for tests and a first look)");
  cmd->add_option("--sweeps", o->sweeps,
                  "Only these sweeps, comma-separated: diffuse-rays, diffuse-order, "
                  "diffuse-bounces, diffuse-accumulate, diffuse-per-vertex, glossy-order, "
                  "glossy-rays, glossy-projection, glossy-accumulate, cpca, window (default: "
                  "all)");
  cmd->add_flag("--json", o->json, "Print every point as JSON on stdout");
  cmd->callback([o] {
    JsonStdout out(o->json);
    Tradeoff run(*o);
    run.run_sweeps();
    run.measure_references();
    run.write_outputs();
  });
}

}  // namespace prt::cli

// prt bake MESH -o OUT.prtb: per-vertex transfer (host/bake/bake.h).
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "host/bake/bake.h"
#include "host/io/bake_file.h"
#include "host/core/brdf.h"
#include "host/pipeline/bake_auto.h"
#include "host/pipeline/compress_auto.h"
#include "host/pipeline/measure.h"
#include "host/io/cpca_file.h"
#include "host/mesh/mesh_frames.h"
#include "host/lighting/environment.h"
#include "render/gl/gl_renderer.h"
#include "host/cli/commands.h"
#include "host/core/error.h"
#include "host/mesh/mesh_io.h"
#include "host/mesh/mesh_subdivide.h"
#include "host/core/sh_projection.h"

namespace prt::cli {

using namespace prt::pipeline;  // the planners and the measurement (host/pipeline)
namespace {

Eigen::Vector3f parse_albedo(const std::string& text) {
  std::vector<float> v;
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stof(part, &used));
      if (used != part.size()) throw std::invalid_argument(part);
    } catch (const std::exception&) {
      throw InputError("--albedo", "'" + text + "' is not R,G,B (three numbers in [0, 1])");
    }
  }
  if (v.size() == 1) v = {v[0], v[0], v[0]};
  if (v.size() != 3)
    throw InputError("--albedo", "'" + text + "' is not R,G,B (three numbers in [0, 1])");
  return {v[0], v[1], v[2]};
}

// A progress bar on stderr: redrawn in place on a terminal, a line per 10% otherwise.
class ProgressBar {
 public:
  explicit ProgressBar(bool enabled) : enabled_(enabled), tty_(isatty(2) != 0) {}
  void update(std::size_t done, std::size_t total, int pass, int passes, std::uint64_t rays) {
    if (!enabled_) return;
    const double t = std::chrono::duration<double>(Clock::now() - start_).count();
    const double frac = (pass + static_cast<double>(done) / static_cast<double>(total)) / passes;
    const int decile = static_cast<int>(frac * 10);
    if (!tty_ && decile == last_decile_ && done != total) return;
    last_decile_ = decile;
    const double eta = frac > 0 ? t * (1 - frac) / frac : 0;
    constexpr int kWidth = 30;
    const int fill = static_cast<int>(frac * kWidth);
    std::fprintf(stderr, "%s[%-*s] %s %d/%d %zu/%zu vertices, %.2f Mrays/s, %.0f s left%s",
                 tty_ ? "\r" : "", kWidth, std::string(fill, '=').c_str(),
                 pass == 0 ? "direct" : "bounce", pass, passes - 1, done, total,
                 t > 0 ? static_cast<double>(rays) / t * 1e-6 : 0.0, eta, tty_ ? "" : "\n");
  }
  void finish() {
    if (enabled_ && tty_) std::fprintf(stderr, "\n");
  }

 private:
  using Clock = std::chrono::steady_clock;
  bool enabled_, tty_;
  int last_decile_ = -1;
  Clock::time_point start_ = Clock::now();
};

// --vertex-rays FILE: whitespace-separated integers, one per vertex. InputError naming the file
// for an unreadable file, a token that is not an integer in [1, 2^24], or a count other than the
// mesh's vertex count (the range and level limits are checked again by the bake).
std::vector<int> read_vertex_rays(const std::string& path, std::size_t vertices) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open the --vertex-rays file");
  std::vector<int> counts;
  std::string token;
  while (in >> token) {
    std::size_t used = 0;
    long long value = 0;
    try {
      value = std::stoll(token, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != token.size() || value < 1 || value > (1 << 24))
      throw InputError(path, "entry " + std::to_string(counts.size()) + " ('" + token +
                                 "') is not a ray count in [1, 16777216]");
    counts.push_back(static_cast<int>(value));
  }
  if (counts.size() != vertices)
    throw InputError(path, "has " + std::to_string(counts.size()) + " ray counts for a mesh of " +
                               std::to_string(vertices) + " vertices");
  return counts;
}

}  // namespace

void register_bake(CLI::App& app) {
  auto* cmd = app.add_subcommand("bake", "Bake per-vertex transfer vectors or matrices");
  struct Opts {
    std::string mesh, out, material = "lambert", albedo = "0.8,0.8,0.8", kind = "diffuse",
                           projection = "ls", scheme = "loop";
    BakeOptions bake;
    bool shadows = true, json = false, quiet = false, automatic = false, uniform_rays = false,
         keep_uncompressed = false, no_check = false;
    double target_error = 0.02;
    std::string env, accumulate = "float", vertex_rays, up = "z", window = "none";
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("MESH", o->mesh, "Mesh file: OBJ, PLY, OFF or STL")->required();
  cmd->add_option("-o,--output", o->out,
                  "Output file, written atomically: a bake (.prtb), or with --auto a compressed "
                  "file (.cpca) with the cluster and PCA counts chosen for --target-error")
      ->required();
  cmd->add_option("--order", o->bake.order, "SH order of the lighting, N_l = order^2")
      ->capture_default_str();
  cmd->add_option("--exit-order", o->bake.exit_order,
                  "SH order of the exit radiance for --kind exit (0: same as --order)")
      ->capture_default_str();
  cmd->add_option("--rays", o->bake.rays, "Rays per vertex")->capture_default_str();
  cmd->add_option("--bounces", o->bake.bounces, "Interreflection bounces")->capture_default_str();
  cmd->add_option("--material", o->material,
                  "lambert, phong:EXPONENT, ward:ALPHA or ward:ALPHA_X,ALPHA_Y")
      ->capture_default_str();
  cmd->add_option("--albedo", o->albedo, "RGB reflectance R,G,B in [0, 1] (or one value)")
      ->capture_default_str();
  cmd->add_option("--kind", o->kind,
                  "diffuse (transfer vectors), exit (exiting-radiance matrices M_p), incident "
                  "(transferred-incident matrices R_p T_p)")
      ->check(CLI::IsMember({"diffuse", "exit", "incident"}))
      ->capture_default_str();
  cmd->add_flag("--shadows,!--no-shadows", o->shadows,
                "Shadowing (default on); --no-shadows casts no direct rays");
  cmd->add_option("--projection", o->projection,
                  "Hemispherical projection: ls (least squares), plain, odd, even")
      ->check(CLI::IsMember({"ls", "plain", "odd", "even"}))
      ->capture_default_str();
  cmd->add_option("--subdivide-to", o->bake.subdivide_to,
                  "Subdivide the mesh up to this many vertices first (0: no subdivision)")
      ->capture_default_str();
  cmd->add_option("--scheme", o->scheme, "Subdivision scheme: loop or butterfly")
      ->check(CLI::IsMember({"loop", "butterfly"}))
      ->capture_default_str();
  cmd->add_option("--device", o->bake.device,
                  "OpenCL device(s): index, P:D, cpu|gpu|accelerator, all, a name substring, "
                  "or a comma-separated list (default: first GPU, else first device)");
  cmd->add_option("--seed", o->bake.seed, "Seed of the sample directions")->capture_default_str();
  cmd->add_option("--accumulate", o->accumulate,
                  "Precision of the sums over rays: float, or double (needs cl_khr_fp64)")
      ->capture_default_str();
  cmd->add_flag("--auto", o->automatic,
                "Choose --kind, --order, --exit-order, --shadows, --bounces and the rays of each "
                "vertex from the scene for --target-error (docs/tradeoff.md), and with a .cpca "
                "output the clusters and PCA vectors; --json lists each choice and why");
  cmd->add_option("--vertex-rays", o->vertex_rays,
                  "A text file of per-vertex ray counts, one integer per vertex of the mesh as "
                  "baked (after --subdivide-to), in vertex order; replaces --rays");
  cmd->add_flag("--uniform-rays", o->uniform_rays,
                "With --auto: the same ray count at every vertex (no per-vertex counts)");
  cmd->add_flag("--keep-uncompressed", o->keep_uncompressed,
                "With --auto and a .cpca output: store the uncompressed transfer too");
  cmd->add_flag("--no-check", o->no_check,
                "With --auto: skip the measurement of the result against the reference after "
                "the bake (" +
                    std::to_string(kAutoCheckVertices) + " vertices x " +
                    std::to_string(kAutoCheckSamples) + " paths)");
  cmd->add_option("--target-error", o->target_error,
                  "With --auto: relative RMS radiance error to meet against the reference")
      ->capture_default_str();
  cmd->add_option("--env", o->env,
                  "With --auto: the environment the error is measured under (default: the "
                  "built-in sky)");
  cmd->add_option("--up", o->up,
                  "The mesh's up axis (x, y or z), recorded in the file: prt render, view and "
                  "reference turn the environment's +z onto it (with --auto the plan is made "
                  "under that lighting)")
      ->capture_default_str();
  cmd->add_option("--window", o->window,
                  "With --auto: the ringing window the file will be rendered with (none, "
                  "hanning, lanczos); the light order is chosen with its cost counted")
      ->capture_default_str();
  cmd->add_flag("--json", o->json, "Print a JSON summary on stdout");
  cmd->add_flag("-q,--quiet", o->quiet, "No progress bar");
  cmd->callback([o, cmd] {
    if (o->automatic)
      for (const char* opt : {"--kind", "--order", "--exit-order", "--rays", "--bounces",
                              "--shadows", "--no-shadows"})
        if (cmd->count(opt) > 0)
          throw InputError("--auto",
                           std::string("chooses ") + opt + " itself: drop one of the two");
    if (!o->automatic && (cmd->count("--target-error") > 0 || cmd->count("--env") > 0))
      throw InputError("--target-error", "--target-error and --env need --auto");
    if (!o->automatic && cmd->count("--window") > 0)
      throw InputError("--window",
                       "needs --auto (the window is chosen at render time: prt "
                       "render --window)");
    const sh::Window window = sh::parse_window(o->window);
    if (!o->vertex_rays.empty() && (o->automatic || cmd->count("--rays") > 0))
      throw InputError("--vertex-rays", o->automatic ? "--auto chooses the rays itself"
                                                     : "replaces --rays: drop one of the two");
    if (!o->automatic && cmd->count("--no-check") > 0)
      throw InputError("--no-check", "needs --auto (only --auto measures its result)");
    if (!o->automatic && cmd->count("--uniform-rays") > 0)
      throw InputError("--uniform-rays", "needs --auto (without it every vertex gets --rays)");
    const bool to_cpca = std::filesystem::path(o->out).extension() == ".cpca";
    if (to_cpca && !o->automatic)
      throw InputError("--output", o->out +
                                       ": a .cpca output needs --auto (else bake to .prtb "
                                       "and run prt compress)");
    if (o->keep_uncompressed && !to_cpca)
      throw InputError("--keep-uncompressed", "needs --auto and a .cpca output");
    BakeOptions bo = o->bake;
    bo.shadows = o->shadows;
    bo.material = parse_material(o->material, parse_albedo(o->albedo));
    bo.kind = parse_transfer_kind(o->kind);
    bo.projection = parse_projection(o->projection);
    bo.accumulate = parse_accumulation(o->accumulate);
    if (o->up.size() != 1) throw InputError("--up", "'" + o->up + "' is not one of x, y, z");
    bo.up = o->up[0];  // validate_bake_options checks the letter
    // --auto picks the kind from the material (refined with the other choices below).
    if (o->automatic)
      bo.kind =
          bo.material.kind == Material::Kind::Lambert ? TransferKind::Diffuse : TransferKind::Exit;
    // Every option is checked before the mesh is read or any work starts.
    validate_bake_options(bo);
    if (o->automatic && !(o->target_error > 0 && o->target_error < 1))
      throw InputError("--target-error", "must be in (0, 1) (a relative RMS radiance error)");
    const auto t0 = std::chrono::steady_clock::now();
    LoadedMesh loaded = load_mesh(o->mesh);  // fatal validation problems throw here
    if (!o->quiet) print_report(o->mesh, loaded.report);
    Mesh mesh = std::move(loaded.mesh);
    if (bo.subdivide_to > 0)
      mesh = subdivide_to(mesh, bo.subdivide_to, parse_subdivision_scheme(o->scheme));
    if (!o->vertex_rays.empty())
      bo.vertex_rays = read_vertex_rays(o->vertex_rays, mesh.positions.size());
    nlohmann::json warnings = nlohmann::json::array();
    nlohmann::json auto_json = nullptr;
    std::uint64_t pilot_rays = 0;
    double plan_s = 0, compress_s = 0;
    AutoPlan plan;
    lighting::Environment env;
    auto num = [](double v) {
      char b[32];
      std::snprintf(b, sizeof b, "%.3g", v);
      return std::string(b);
    };
    auto warn = [&](const std::string& w) {
      warnings.push_back(w);
      std::fprintf(stderr, "warning: %s\n", w.c_str());
    };
    if (o->automatic) {
      if (!mesh.has_frames()) compute_frames(mesh);
      env = o->env.empty() ? lighting::builtin_environment() : lighting::load_environment(o->env);
      const auto t_plan = std::chrono::steady_clock::now();
      plan = plan_auto_bake(mesh, bo, o->target_error, env, !o->uniform_rays, window);
      plan_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_plan).count();
      bo = plan.options;
      validate_bake_options(bo);
      pilot_rays = plan.pilot_rays;
      nlohmann::json choices = nlohmann::json::array();
      for (const AutoChoice& c : plan.choices) {
        choices.push_back({{"option", c.option}, {"value", c.value}, {"reason", c.reason}});
        if (!o->quiet && !o->json)
          std::fprintf(stderr, "auto: %s %s: %s\n", c.option.c_str(), c.value.c_str(),
                       c.reason.c_str());
      }
      if (!o->quiet && !o->json && !to_cpca)
        std::fprintf(stderr, "auto: then compress with: %s\n", plan.compress_hint.c_str());
      auto_json = {{"target_error", o->target_error},
                   {"environment", env.name},
                   {"up", std::string(1, bo.up)},
                   {"window", sh::to_string(window)},
                   {"choices", choices},
                   {"pilot_rays", plan.pilot_rays},
                   {"probe_seconds", plan.probe_seconds},
                   {"probe_noise", plan.probe_noise},
                   {"parts",
                    {{"truncation", plan.truncation_error},
                     {"truncation_bound", plan.truncation_bound},
                     {"truncation_estimate", plan.truncation_estimate},
                     {"sampling", plan.sampling_error},
                     {"compression_share", plan.compression_share}}},
                   {"expected_error", plan.expected_error}};
      if (!to_cpca) auto_json["compress"] = plan.compress_hint;
      for (const std::string& w : plan.warnings) warn("--target-error: " + w);
      if (!to_cpca) {
        if (!o->quiet && !o->json)
          std::fprintf(stderr,
                       "auto: predicted error %.3g (truncation %.3g, sampling %.3g, "
                       "compression's share %.3g) against the target %.3g\n",
                       plan.expected_error, plan.truncation_error, plan.sampling_error,
                       plan.compression_share, o->target_error);
        if (o->no_check && plan.expected_error > o->target_error)
          warn("--target-error: the expected error " + num(plan.expected_error) +
               " is above the target " + num(o->target_error));
      }
    }
    const double prep_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // A lobe narrower than the orders can hold is baked, blurred to the orders' width: say so
    // before the work starts (host/core/brdf.h lobe_resolution_warning).
    if (bo.kind != TransferKind::Diffuse) {
      const int exit_order = bo.exit_order > 0 ? bo.exit_order : bo.order;
      const std::string w = lobe_resolution_warning(
          bo.material, bo.kind == TransferKind::Exit ? exit_order : bo.order, bo.order);
      if (!w.empty()) {
        warnings.push_back(w);
        if (!o->quiet || o->json) std::fprintf(stderr, "warning: --material: %s\n", w.c_str());
      }
    }

    // --auto measures what it made: the result against the reference on sample vertices
    // (host/pipeline/measure.h check_bake, the measure of prt reference), which sees what the
    // parts do not model (the bounce's interpolation of transfer over the triangles it hits,
    // among others). The measurement becomes the expected error, with `pending` (the
    // compression's share, for a .prtb that is still to be compressed) added in quadrature;
    // the parts' figure stays as predicted_error.
    const auto check = [&](const BakeFile& baked, const cpca::Model* model, double predicted,
                           double pending) {
      auto_json["predicted_error"] = predicted;
      if (o->no_check) return;
      const bool talk = !o->quiet && !o->json;
      if (talk)
        std::fprintf(stderr, "auto: checking the result against the reference (%zu x %zu)\n",
                     kAutoCheckVertices, kAutoCheckSamples);
      const BakeCheck c = check_bake(baked, model, bo.material, env, window, kAutoCheckVertices,
                                     kAutoCheckSamples, bo.seed + kAutoCheckSeedOffset);
      auto_json["check"] = {{"total", c.total},         {"reference_noise", c.noise},
                            {"corrected", c.corrected}, {"vertices", c.vertices},
                            {"samples", c.samples},     {"seconds", c.seconds}};
      const double expected = std::sqrt(c.corrected * c.corrected + pending * pending);
      auto_json["expected_error"] = expected;
      if (talk)
        std::fprintf(stderr,
                     "auto: measured error %.3g (the reference's noise %.2g removed: %.3g; "
                     "%.1f s), predicted %.3g, target %.3g\n",
                     c.total, c.noise, c.corrected, c.seconds, predicted, o->target_error);
      if (c.noise > kAutoCheckNoiseFraction * c.total)
        warn("--target-error: the check's reference noise " + num(c.noise) +
             " is more than 1/3 of the measured error " + num(c.total) +
             ": the measurement is not resolved");
      if (expected > o->target_error) {
        const double outside =
            expected > predicted ? std::sqrt(expected * expected - predicted * predicted) : 0.0;
        warn("--target-error: measured after the bake: " + num(expected) +
             (pending > 0 ? " (the reference's noise removed, the compression's share added)"
                          : " (the reference's noise removed)") +
             " is above the target " + num(o->target_error) +
             (outside > 0.5 * o->target_error
                  ? "; " + num(outside) +
                        " of it (in quadrature) is outside the planned parts (truncation, "
                        "sampling, compression), e.g. the bounce's interpolation of transfer "
                        "over large triangles (docs/tradeoff.md); --subdivide-to lowers that"
                  : std::string()));
      }
    };

    ProgressBar bar(!o->quiet);
    BakeStats stats;
    BakeFile file = bake(mesh, bo, &stats,
                         [&](std::size_t done, std::size_t total, int pass, int passes,
                             std::uint64_t rays) { bar.update(done, total, pass, passes, rays); });
    bar.finish();
    nlohmann::json compression = nullptr;
    if (to_cpca) {
      const bool talk = !o->quiet && !o->json;
      if (talk)
        std::fprintf(stderr,
                     "auto: compressing: cluster counts from the largest down, to a "
                     "relative squared error of (E/2)^2\n");
      const auto t_compress = std::chrono::steady_clock::now();
      const AutoCompression ac = plan_auto_compression(
          file, o->target_error,
          talk ? cpca::Progress([](const char* phase, int step, int total, double error) {
            if (std::string_view(phase) == "lbg" && step == 1)
              std::fprintf(stderr, "auto: compress: %d clusters\n", total);
            (void)error;
          })
               : cpca::Progress(),
          plan.compression_share);
      compress_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t_compress).count();
      for (const AutoChoice& c : ac.choices) {
        auto_json["choices"].push_back(
            {{"option", c.option}, {"value", c.value}, {"reason", c.reason}});
        if (!o->quiet && !o->json)
          std::fprintf(stderr, "auto: %s %s: %s\n", c.option.c_str(), c.value.c_str(),
                       c.reason.c_str());
      }
      nlohmann::json tried = nlohmann::json::array();
      for (const auto& c : ac.tried)
        tried.push_back({{"clusters", c.clusters},
                         {"average_pca", c.average_pca},
                         {"relative_error", c.relative_error},
                         {"storage_floats", c.storage_floats},
                         {"seconds", c.seconds},
                         {"meets", c.meets}});
      // The compression's radiance error under the plan's lighting, measured (what prt reference
      // reports as "compression"), replaces its share in the prediction.
      const double c_err = compression_radiance_error(
          file, ac.model, lighting::environment_lighting(env, static_cast<int>(bo.order)),
          kAutoCompressionSamples, bo.seed + 7);
      if (c_err > plan.compression_share * kAutoCompressionSlack)
        warn(std::string("--target-error: ") + "the compression's radiance error is " + num(c_err) +
             ", above its share " + num(plan.compression_share) +
             (ac.stats.relative_error > ac.target * (1 + 1e-6)
                  ? " (no cluster count met the transfer target " + num(ac.target) +
                        " within the renderer's " + std::to_string(gl::kMaxRendererPca) +
                        " PCA vectors)"
                  : std::string()));
      const double expected = std::sqrt(plan.truncation_error * plan.truncation_error +
                                        plan.sampling_error * plan.sampling_error + c_err * c_err);
      auto_json["parts"]["compression"] = c_err;
      auto_json["expected_error"] = expected;
      if (!o->quiet && !o->json)
        std::fprintf(stderr,
                     "auto: predicted error %.3g (truncation %.3g, sampling %.3g, "
                     "compression %.3g) against the target %.3g\n",
                     expected, plan.truncation_error, plan.sampling_error, c_err, o->target_error);
      if (o->no_check && expected > o->target_error)
        warn("--target-error: the expected error " + num(expected) + " is above the target " +
             num(o->target_error));
      check(file, &ac.model, expected, 0.0);
      compression = {{"clusters", ac.model.clusters},
                     {"radiance_error", c_err},
                     {"average_pca", ac.stats.average_pca},
                     {"max_pca", ac.model.max_pca},
                     {"relative_error", ac.stats.relative_error},
                     {"target", ac.target},
                     {"storage_floats", cpca::storage_floats(ac.model)},
                     {"tried", tried}};
      write_cpca(o->out,
                 make_cpca_file(file, ac.model, ac.stats, ac.options, o->keep_uncompressed));
    } else {
      if (o->automatic) check(file, nullptr, plan.expected_error, plan.compression_share);
      write_bake(o->out, file);
    }
    const auto bytes = std::filesystem::file_size(o->out);
    const double rps = stats.seconds > 0 ? static_cast<double>(stats.rays) / stats.seconds : 0;
    nlohmann::json levels = nlohmann::json::array();
    double ray_sum = 0;
    for (const auto& l : stats.levels) {
      levels.push_back({{"rays", l.rays}, {"vertices", l.vertices}});
      ray_sum += static_cast<double>(l.rays) * static_cast<double>(l.vertices);
    }
    const nlohmann::json rays_per_vertex =
        bo.vertex_rays.empty()
            ? nlohmann::json(bo.rays)
            : nlohmann::json{{"min", stats.levels.front().rays},
                             {"max", stats.levels.back().rays},
                             {"mean", ray_sum / static_cast<double>(stats.vertices)}};
    if (o->json) {
      nlohmann::json devices = nlohmann::json::array();
      for (const auto& d : stats.devices)
        devices.push_back({{"name", d.name},
                           {"batches", d.batches},
                           {"vertices", d.vertices},
                           {"integrate_seconds", d.integrate_seconds}});
      print_json({{"output", o->out},
                  {"bytes", bytes},
                  {"kind", to_string(bo.kind)},
                  {"up", std::string(1, file.header.up)},
                  {"vertices", stats.vertices},
                  {"triangles", file.header.triangles},
                  {"channels", file.header.channels},
                  {"rows", file.header.rows()},
                  {"cols", file.header.cols()},
                  {"rays", stats.rays + pilot_rays},
                  {"rays_per_vertex", rays_per_vertex},
                  {"ray_levels", levels},
                  {"accumulate", to_string(bo.accumulate)},
                  {"compression", compression},
                  {"seconds", stats.seconds},
                  {"rays_per_second", rps},
                  {"ray_seconds", stats.ray_seconds},
                  {"integrate_seconds", stats.integrate_seconds},
                  {"setup_seconds", stats.setup_seconds},
                  {"mesh_seconds", prep_s},
                  {"plan_seconds", plan_s},
                  {"compress_seconds", compress_s},
                  {"warnings", warnings},
                  {"auto", auto_json},
                  {"devices", devices}});
      return;
    }
    std::printf(
        "%s: %s transfer, %zu vertices x %u channel(s) x %u x %u, %llu rays in %.2f s "
        "(%.2f Mrays/s; rays %.2f s, integration %.2f s thread time), %ju bytes\n",
        o->out.c_str(), to_string(bo.kind), stats.vertices, file.header.channels,
        file.header.rows(), file.header.cols(), static_cast<unsigned long long>(stats.rays),
        stats.seconds, rps * 1e-6, stats.ray_seconds, stats.integrate_seconds,
        static_cast<std::uintmax_t>(bytes));
    for (const auto& d : stats.devices)
      std::printf("  device %s: %zu batches, %zu vertices\n", d.name.c_str(), d.batches,
                  d.vertices);
    if (stats.levels.size() > 1) {
      std::printf("  rays per vertex:");
      for (const auto& l : stats.levels) std::printf(" %zu x %d", l.vertices, l.rays);
      std::printf(" (mean %.1f)\n", ray_sum / static_cast<double>(stats.vertices));
    }
    if (!compression.is_null())
      std::printf(
          "  compressed: %zu clusters, mean n' %.2f, relative squared error %.3g "
          "(target %.3g)\n",
          compression["clusters"].get<std::size_t>(), compression["average_pca"].get<double>(),
          compression["relative_error"].get<double>(), compression["target"].get<double>());
  });
}

}  // namespace prt::cli

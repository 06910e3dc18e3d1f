// prt bake MESH -o OUT.prtb: per-vertex transfer (host/bake/bake.h).
#include <malloc.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "host/bake/bake.h"
#include "host/bake/bake_share.h"
#include "host/bake/subsurface.h"
#include "host/dist/bake_fingerprint.h"
#if PRT_HAVE_MPI
#include "host/dist/mpi_bake_job.h"
#include "host/dist/mpi_bake_share.h"
#include "host/dist/mpi_session.h"
#endif
#include "host/io/atomic_file.h"
#include "host/io/vertex_rays.h"
#include "host/io/bake_file.h"
#include "host/core/brdf.h"
#include "host/pipeline/bake_auto.h"
#include "host/pipeline/compress_auto.h"
#include "host/pipeline/measure.h"
#include "host/pipeline/orientation.h"
#include "host/io/cpca_file.h"
#include "host/io/system_resources.h"
#include "host/mesh/mesh_frames.h"
#include "host/lighting/environment.h"
#include "render/gl/gl_renderer.h"
#include "host/cli/command_job.h"
#include "host/cli/commands.h"
#include "host/cli/option_checks.h"
#include "host/core/error.h"
#include "host/mesh/mesh_io.h"
#include "host/io/vertex_albedo.h"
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
  // `gather_last`: the last pass is the subsurface dipole gather (host/bake/subsurface.h).
  ProgressBar(bool enabled, bool gather_last)
      : enabled_(enabled), tty_(isatty(2) != 0), gather_last_(gather_last) {}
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
                 pass == 0 ? "direct" : (gather_last_ && pass == passes - 1 ? "dipole" : "bounce"),
                 pass, passes - 1, done, total,
                 t > 0 ? static_cast<double>(rays) / t * 1e-6 : 0.0, eta, tty_ ? "" : "\n");
  }
  void finish() {
    if (enabled_ && tty_) std::fprintf(stderr, "\n");
  }

 private:
  using Clock = std::chrono::steady_clock;
  bool enabled_, tty_, gather_last_;
  int last_decile_ = -1;
  Clock::time_point start_ = Clock::now();
};

// The processes that run one `prt bake` (host/cli/command_job.h): they compare fingerprints
// of the options and the mesh, and share the passes.
class BakeJob : public CommandJob {
 public:
  BakeJob() : CommandJob("a bake") {}

  // Stops the job if any rank bakes other options or another mesh than rank 0.
  void check_same(const BakeOptions& options, const Mesh& mesh) const {
#if PRT_HAVE_MPI
    if (shared())
      dist::check_same_bake(*session(), dist::bake_options_fingerprint(options),
                            dist::mesh_fingerprint(mesh));
#else
    (void)options;
    (void)mesh;
#endif
  }
  // The share the bake runs on; null alone.
  std::unique_ptr<BakeShare> share() const {
#if PRT_HAVE_MPI
    if (shared()) return std::make_unique<dist::MpiBakeShare>(*session());
#endif
    return nullptr;
  }
  // The job's statistics on rank 0.
  void reduce(BakeStats& stats) const {
#if PRT_HAVE_MPI
    if (shared()) dist::reduce_bake_stats(*session(), stats);
#else
    (void)stats;
#endif
  }
};

// The options of `prt bake`.
struct BakeCommandOptions {
  std::string mesh, out, material = "lambert", albedo = "0.8,0.8,0.8", kind = "diffuse",
                         projection = "ls", scheme = "loop";
  BakeOptions bake;
  bool flip = false;
  bool shadows = true, json = false, quiet = false, automatic = false, uniform_rays = false,
       keep_uncompressed = false, no_check = false;
  double target_error = 0.02;
  double scale = 1.0;  // scene units per millimetre, for subsurface presets
  std::string memory_limit = "0";  // --memory-limit (0: the system's available memory)
  std::string env, accumulate = "float", vertex_rays, up = "z", window = "none";
  std::string albedo_from = "auto";
};

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return std::string(b);
}

// One `prt bake`: the options checked against each other, the mesh, with --auto the plan, the
// bake, with --auto the compression (.cpca) and the check against the reference, the file
// written, and the summary printed.
class BakeCommand {
 public:
  BakeCommand(const BakeCommandOptions& o, const CLI::App& cmd, const BakeJob& job)
      : o_(o), job_(job) {
    options(cmd);
  }
  void run();

 private:
  void options(const CLI::App& cmd);
  void load();
  void plan();
  void warn_lobe();
  void check_medium_scale();
  void check(const BakeFile& baked, const cpca::Model* model, double predicted, double pending);
  void compress_to_cpca(const BakeFile& file);
  void print(const BakeFile& file, const BakeStats& stats) const;
  bool talk() const { return !o_.quiet && !o_.json; }
  void warn(const std::string& w) {
    warnings_.push_back(w);
    std::fprintf(stderr, "warning: %s\n", w.c_str());
  }

  const BakeCommandOptions& o_;
  const BakeJob& job_;
  BakeOptions bo_;
  sh::Window window_ = sh::Window::None;
  AlbedoFrom albedo_from_;
  bool to_cpca_ = false;
  std::chrono::steady_clock::time_point t0_;
  Mesh mesh_;
  nlohmann::json warnings_ = nlohmann::json::array();
  nlohmann::json auto_json_ = nullptr;
  nlohmann::json compression_ = nullptr;
  std::uint64_t pilot_rays_ = 0;
  double plan_s_ = 0, compress_s_ = 0, prep_s_ = 0;
  std::uint64_t memory_limit_ = 0;  // --memory-limit in bytes (0: the system's figure)
  Footprint footprint_;
  AutoPlan plan_;
  std::optional<AutoChoice> medium_choice_;  // --auto's Lambert for a sub-vertex medium
  lighting::Environment env_;
};

// Every option is checked, alone and against the others, before the mesh is read or any work
// starts.
void BakeCommand::options(const CLI::App& cmd) {
  const BakeCommandOptions* o = &o_;
  memory_limit_ = parse_byte_size("memory-limit", o->memory_limit);  // before any work
  if (o->automatic)
    for (const char* opt :
         {"--kind", "--order", "--exit-order", "--rays", "--bounces", "--shadows", "--no-shadows"})
      if (cmd.count(opt) > 0)
        throw InputError("--auto", std::string("chooses ") + opt + " itself: drop one of the two");
  if (!o->automatic && (cmd.count("--target-error") > 0 || cmd.count("--env") > 0))
    throw InputError("--target-error", "--target-error and --env need --auto");
  if (!o->automatic && cmd.count("--window") > 0)
    throw InputError("--window",
                     "needs --auto (the window is chosen at render time: prt "
                     "render --window)");
  window_ = sh::parse_window(o->window);
  if (!o->vertex_rays.empty() && (o->automatic || cmd.count("--rays") > 0))
    throw InputError("--vertex-rays", o->automatic ? "--auto chooses the rays itself"
                                                   : "replaces --rays: drop one of the two");
  if (!o->automatic && cmd.count("--no-check") > 0)
    throw InputError("--no-check", "needs --auto (only --auto measures its result)");
  if (!o->automatic && cmd.count("--uniform-rays") > 0)
    throw InputError("--uniform-rays", "needs --auto (without it every vertex gets --rays)");
  to_cpca_ = std::filesystem::path(o->out).extension() == ".cpca";
  check_output("--output", o->out, {".prtb", ".cpca"}, {o->mesh, o->vertex_rays, o->env});
  if (to_cpca_ && !o->automatic)
    throw InputError("--output", o->out +
                                     ": a .cpca output needs --auto (else bake to .prtb "
                                     "and run prt compress)");
  if (o->keep_uncompressed && !to_cpca_)
    throw InputError("--keep-uncompressed", "needs --auto and a .cpca output");
  BakeOptions& bo = bo_;
  bo = o->bake;
  bo.shadows = o->shadows;
  const bool subsurface = o->material.rfind("subsurface", 0) == 0;
  if (subsurface && cmd.count("--albedo") > 0)
    throw InputError("--albedo", "does not apply to a subsurface material: its colour follows "
                                 "from its coefficients (docs/subsurface.md)");
  if (!subsurface && cmd.count("--scale") > 0)
    throw InputError("--scale", "converts subsurface presets (--material subsurface:PRESET) and "
                                "nothing else");
  bo.material = parse_material(
      o->material, subsurface ? Eigen::Vector3f::Ones() : parse_albedo(o->albedo), o->scale);
  albedo_from_ = parse_albedo_from(o->albedo_from);
  // An explicit --albedo is one albedo for the whole mesh: the file's colours are not read then.
  if (cmd.count("--albedo") > 0) {
    if (albedo_from_.source != AlbedoFrom::Source::Auto &&
        albedo_from_.source != AlbedoFrom::Source::None)
      throw InputError("--albedo", "gives the whole mesh one albedo, --albedo-from " +
                                       o->albedo_from + " one per vertex: drop one of the two");
    albedo_from_.source = AlbedoFrom::Source::None;
  }
  if (subsurface) albedo_from_.source = AlbedoFrom::Source::None;
  bo.kind = parse_transfer_kind(o->kind);
  bo.projection = parse_projection(o->projection);
  bo.accumulate = parse_accumulation(o->accumulate);
  if (o->up.size() != 1) throw InputError("--up", "'" + o->up + "' is not one of x, y, z");
  bo.up = o->up[0];  // validate_bake_options checks the letter
  // --auto picks the kind from the material (refined with the other choices in plan()).
  if (o->automatic)
    bo.kind =
        bo.material.kind == Material::Kind::Lambert ? TransferKind::Diffuse : TransferKind::Exit;
  validate_bake_options(bo);
  if (job_.size() > 1 && o->automatic)
    throw InputError("--auto",
                     "plans, checks and compresses in one process, not under mpirun "
                     "with several ranks: bake with the options it prints, or run "
                     "--auto without mpirun");
  if (o->automatic && !(o->target_error > 0 && o->target_error < 1))
    throw InputError("--target-error", "must be in (0, 1) (a relative RMS radiance error)");
}

// The mesh (fatal validation problems throw here), subdivided, and its per-vertex rays.
void BakeCommand::load() {
  t0_ = std::chrono::steady_clock::now();
  LoadedMesh loaded = load_mesh(o_.mesh);
  print_report(o_.mesh, loaded.report);  // warnings print with --quiet too
  VertexAlbedo albedo = vertex_albedo(loaded, o_.mesh, albedo_from_);
  for (const std::string& note : albedo.notes) warn(note);
  if (talk()) std::fprintf(stderr, "albedo: %s\n", albedo.description.c_str());
  if (!albedo.albedo.empty()) {
    bo_.material.albedo.setOnes();  // replaced by the vertices' own
    bo_.albedo_from = albedo.description;
  }
  mesh_ = std::move(loaded.mesh);
  mesh_.albedo = std::move(albedo.albedo);
  if (o_.flip) flip_winding(mesh_);
  if (bo_.subdivide_to > 0)
    mesh_ = subdivide_to(mesh_, bo_.subdivide_to, parse_subdivision_scheme(o_.scheme));
  // Inward faces bake nearly black: the validation's volume test sees closed meshes only, this
  // sees open ones too.
  if (!mesh_.has_frames()) compute_frames(mesh_);
  const std::string w = orientation_warning(check_orientation(mesh_), o_.mesh);
  if (!w.empty()) warn(w);
  if (bo_.material.medium) check_medium_scale();
  if (!o_.vertex_rays.empty())
    bo_.vertex_rays = read_vertex_rays(o_.vertex_rays, mesh_.positions.size());
  // The reader's and the check's freed memory goes back to the system before the bake's peak
  // (glibc's heap keeps it otherwise: 82 MiB after a 1.66-million-vertex PLY).
#if defined(__GLIBC__)
  malloc_trim(0);
#endif
}

// A subsurface medium far finer than the mesh is Lambert (--auto bakes it so, and says why);
// one far coarser than the mesh is warned about (host/bake/subsurface.h classify_medium_scale).
void BakeCommand::check_medium_scale() {
  Eigen::Vector3f lo = mesh_.positions[0], hi = lo;
  for (const auto& p : mesh_.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  std::string why;
  const MediumScale m = classify_medium_scale(*bo_.material.medium, mean_edge_length(mesh_),
                                              double((hi - lo).norm()), &why);
  if (m == MediumScale::Resolved) return;
  if (m == MediumScale::BelowVertexSpacing && o_.automatic &&
      bo_.material.kind == Material::Kind::Lambert) {
    const Eigen::Vector3f rd = bo_.material.albedo;
    bo_.material = Material();
    bo_.material.albedo = rd;
    char value[96];
    std::snprintf(value, sizeof value, "lambert, albedo %.4g,%.4g,%.4g", rd.x(), rd.y(), rd.z());
    medium_choice_ = AutoChoice{"--material", value, why};
    return;
  }
  warn("--material: " + why);
}

// --auto: the plan (host/pipeline/bake_auto.h) replaces the options; its choices and parts go
// to stderr and to the JSON's "auto".
void BakeCommand::plan() {
  if (!mesh_.has_frames()) compute_frames(mesh_);
  env_ = o_.env.empty() ? lighting::builtin_environment() : lighting::load_environment(o_.env);
  const auto t_plan = std::chrono::steady_clock::now();
  // A subsurface medium is planned as what it blurs (host/pipeline/bake_auto.h).
  plan_ = plan_auto_bake_material(mesh_, bo_, o_.target_error, env_, !o_.uniform_rays, window_);
  plan_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_plan).count();
  bo_ = plan_.options;
  if (medium_choice_) plan_.choices.insert(plan_.choices.begin(), *medium_choice_);
  validate_bake_options(bo_);
  pilot_rays_ = plan_.pilot_rays;
  nlohmann::json choices = nlohmann::json::array();
  for (const AutoChoice& c : plan_.choices) {
    choices.push_back({{"option", c.option}, {"value", c.value}, {"reason", c.reason}});
    if (talk())
      std::fprintf(stderr, "auto: %s %s: %s\n", c.option.c_str(), c.value.c_str(),
                   c.reason.c_str());
  }
  if (talk() && !to_cpca_)
    std::fprintf(stderr, "auto: then compress with: %s\n", plan_.compress_hint.c_str());
  auto_json_ = {{"target_error", o_.target_error},
                {"environment", env_.name},
                {"up", std::string(1, bo_.up)},
                {"window", sh::to_string(window_)},
                {"choices", choices},
                {"pilot_rays", plan_.pilot_rays},
                {"probe_seconds", plan_.probe_seconds},
                {"probe_noise", plan_.probe_noise},
                {"parts",
                 {{"truncation", plan_.truncation_error},
                  {"truncation_bound", plan_.truncation_bound},
                  {"truncation_estimate", plan_.truncation_estimate},
                  {"sampling", plan_.sampling_error},
                  {"compression_share", plan_.compression_share}}},
                {"expected_error", plan_.expected_error}};
  if (!to_cpca_) auto_json_["compress"] = plan_.compress_hint;
  for (const std::string& w : plan_.warnings) warn("--target-error: " + w);
  if (!to_cpca_) {
    if (talk())
      std::fprintf(stderr,
                   "auto: predicted error %.3g (truncation %.3g, sampling %.3g, "
                   "compression's share %.3g) against the target %.3g\n",
                   plan_.expected_error, plan_.truncation_error, plan_.sampling_error,
                   plan_.compression_share, o_.target_error);
    if (o_.no_check && plan_.expected_error > o_.target_error)
      warn("--target-error: the expected error " + num(plan_.expected_error) +
           " is above the target " + num(o_.target_error));
  }
}

// A lobe narrower than the orders can hold is baked, blurred to the orders' width: say so
// before the work starts (host/core/brdf.h lobe_resolution_warning).
void BakeCommand::warn_lobe() {
  if (bo_.kind == TransferKind::Diffuse) return;
  const int exit_order = bo_.exit_order > 0 ? bo_.exit_order : bo_.order;
  const std::string w = lobe_resolution_warning(
      bo_.material, bo_.kind == TransferKind::Exit ? exit_order : bo_.order, bo_.order);
  if (w.empty()) return;
  warnings_.push_back(w);
  std::fprintf(stderr, "warning: --material: %s\n", w.c_str());
}

// --auto measures what it made: the result against the reference on sample vertices
// (host/pipeline/measure.h check_bake, the measure of prt reference), which sees what the parts
// do not model (the bounce's interpolation of transfer over the triangles it hits, among
// others). The measurement becomes the expected error, with `pending` (the compression's share,
// for a .prtb that is still to be compressed) added in quadrature; the parts' figure stays as
// predicted_error.
void BakeCommand::check(const BakeFile& baked, const cpca::Model* model, double predicted,
                        double pending) {
  auto_json_["predicted_error"] = predicted;
  if (o_.no_check) return;
  if (talk())
    std::fprintf(stderr, "auto: checking the result against the reference (%zu x %zu)\n",
                 kAutoCheckVertices, kAutoCheckSamples);
  const BakeCheck c = check_bake(baked, model, bo_.material, env_, window_, kAutoCheckVertices,
                                 kAutoCheckSamples, bo_.seed + kAutoCheckSeedOffset);
  // The expected error and its interval at kAutoCheckSigmas standard errors of the squared figure.
  const double c2 = c.corrected * c.corrected, p2 = pending * pending;
  const double band = kAutoCheckSigmas * c.corrected_sq_std_error;
  const double expected = std::sqrt(c2 + p2);
  const double low = std::sqrt(std::max(0.0, c2 - band) + p2), high = std::sqrt(c2 + band + p2);
  auto_json_["check"] = {{"total", c.total},         {"reference_noise", c.noise},
                         {"corrected", c.corrected}, {"expected_interval", {low, high}},
                         {"vertices", c.vertices},   {"samples", c.samples},
                         {"seconds", c.seconds}};
  auto_json_["expected_error"] = expected;
  const double target = o_.target_error;
  if (talk())
    std::fprintf(stderr,
                 "auto: measured error %.3g (the reference's noise %.2g removed: %.3g; "
                 "%.1f s), predicted %.3g, target %.3g\n",
                 c.total, c.noise, c.corrected, c.seconds, predicted, target);
  // Resolved when the target lies outside the interval.
  if (low < target && target < high)
    warn("--target-error: the check cannot tell whether the target " + num(target) +
         " is met: it expects " + num(expected) + " (the reference's noise " + num(c.noise) +
         " removed), between " + num(low) + " and " + num(high) + " at two standard errors");
  if (expected <= target) return;
  const double outside =
      expected > predicted ? std::sqrt(expected * expected - predicted * predicted) : 0.0;
  warn("--target-error: measured after the bake: " + num(expected) +
       (pending > 0 ? " (the reference's noise removed, the compression's share added)"
                    : " (the reference's noise removed)") +
       " is above the target " + num(target) +
       (outside > 0.5 * target
            ? "; " + num(outside) +
                  " of it (in quadrature) is outside the planned parts (truncation, "
                  "sampling, compression), e.g. the bounce's interpolation of transfer "
                  "over large triangles (docs/tradeoff.md); --subdivide-to lowers that"
            : std::string()));
}

// --auto to a .cpca: cluster and PCA counts for the target (host/pipeline/compress_auto.h), the
// compression's radiance error measured, the check, and the file written.
void BakeCommand::compress_to_cpca(const BakeFile& file) {
  if (talk())
    std::fprintf(stderr,
                 "auto: compressing: cluster counts from the largest down, to a "
                 "relative squared error of (E/2)^2\n");
  const auto t_compress = std::chrono::steady_clock::now();
  const AutoCompression ac = plan_auto_compression(
      file, o_.target_error,
      talk() ? cpca::Progress([](const char* phase, int step, int total, double error) {
        if (std::string_view(phase) == "lbg" && step == 1)
          std::fprintf(stderr, "auto: compress: %d clusters\n", total);
        (void)error;
      })
             : cpca::Progress(),
      plan_.compression_share);
  compress_s_ =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_compress).count();
  for (const AutoChoice& c : ac.choices) {
    auto_json_["choices"].push_back(
        {{"option", c.option}, {"value", c.value}, {"reason", c.reason}});
    if (talk())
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
      file, ac.model, lighting::environment_lighting(env_, static_cast<int>(bo_.order)),
      kAutoCompressionSamples, bo_.seed + 7);
  if (c_err > plan_.compression_share * kAutoCompressionSlack)
    warn(std::string("--target-error: ") + "the compression's radiance error is " + num(c_err) +
         ", above its share " + num(plan_.compression_share) +
         (ac.stats.relative_error > ac.target * (1 + 1e-6)
              ? " (no cluster count met the transfer target " + num(ac.target) +
                    " within the renderer's " + std::to_string(gl::kMaxRendererPca) +
                    " PCA vectors)"
              : std::string()));
  const double expected = std::sqrt(plan_.truncation_error * plan_.truncation_error +
                                    plan_.sampling_error * plan_.sampling_error + c_err * c_err);
  auto_json_["parts"]["compression"] = c_err;
  auto_json_["expected_error"] = expected;
  if (talk())
    std::fprintf(stderr,
                 "auto: predicted error %.3g (truncation %.3g, sampling %.3g, "
                 "compression %.3g) against the target %.3g\n",
                 expected, plan_.truncation_error, plan_.sampling_error, c_err, o_.target_error);
  if (o_.no_check && expected > o_.target_error)
    warn("--target-error: the expected error " + num(expected) + " is above the target " +
         num(o_.target_error));
  check(file, &ac.model, expected, 0.0);
  compression_ = {{"clusters", ac.model.clusters},
                  {"radiance_error", c_err},
                  {"average_pca", ac.stats.average_pca},
                  {"max_pca", ac.model.max_pca},
                  {"relative_error", ac.stats.relative_error},
                  {"target", ac.target},
                  {"storage_floats", cpca::storage_floats(ac.model)},
                  {"tried", tried}};
  write_cpca(o_.out, make_cpca_file(file, ac.model, ac.stats, ac.options, o_.keep_uncompressed));
}

void BakeCommand::run() {
  load();
  job_.check_same(bo_, mesh_);
  if (o_.automatic) plan();
  prep_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  warn_lobe();
  // Alone, a plain .prtb is written as it is baked (its last pass streamed to the file);
  // shared, rank 0 writes what the ranks gathered; --auto and .cpca outputs need the transfer.
  const bool to_file = !job_.shared() && !to_cpca_ && !o_.automatic;
  footprint_ = bake_footprint(mesh_, bo_, to_file && bake_streams(bo_, nullptr));
  check_fits(footprint_, "the bake", o_.out, memory_limit_);
  ProgressBar bar(!o_.quiet && job_.root(), bo_.material.medium.has_value());
  BakeStats stats;
  const std::unique_ptr<BakeShare> share = job_.share();
  const BakeProgress progress = [&](std::size_t done, std::size_t total, int pass, int passes,
                                    std::uint64_t rays) {
    bar.update(done, total, pass, passes, rays);
  };
  BakeFile file = to_file ? bake_to_file(std::move(mesh_), o_.out, bo_, &stats, progress)
                          : bake(std::move(mesh_), bo_, &stats, progress, share.get());
  bar.finish();
  job_.reduce(stats);
  if (!job_.root()) {  // rank 0 holds the result
    job_.wait_for_root();
    return;
  }
  if (to_cpca_) {
    compress_to_cpca(file);
  } else if (!to_file) {
    if (o_.automatic) check(file, nullptr, plan_.expected_error, plan_.compression_share);
    write_bake(o_.out, file);
  }
  print(file, stats);
  job_.wait_for_root();
}

// The summary: JSON on stdout with --json, else a few lines.
void BakeCommand::print(const BakeFile& file, const BakeStats& stats) const {
  const BakeOptions& bo = bo_;
  const auto bytes = std::filesystem::file_size(o_.out);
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
  if (o_.json) {
    nlohmann::json devices = nlohmann::json::array();
    for (const auto& d : stats.devices)
      devices.push_back({{"name", d.name},
                         {"batches", d.batches},
                         {"vertices", d.vertices},
                         {"integrate_seconds", d.integrate_seconds}});
    print_json({{"output", o_.out},
                {"bytes", bytes},
                {"kind", to_string(bo.kind)},
                {"up", std::string(1, file.header.up)},
                {"vertices", stats.vertices},
                {"triangles", file.header.triangles},
                {"channels", file.header.channels},
                {"rows", file.header.rows()},
                {"cols", file.header.cols()},
                {"rays", stats.rays + pilot_rays_},
                {"rays_per_vertex", rays_per_vertex},
                {"ray_levels", levels},
                {"accumulate", to_string(bo.accumulate)},
                {"compression", compression_},
                {"seconds", stats.seconds},
                {"rays_per_second", rps},
                {"ray_seconds", stats.ray_seconds},
                {"integrate_seconds", stats.integrate_seconds},
                {"setup_seconds", stats.setup_seconds},
                {"mesh_seconds", prep_s_},
                {"plan_seconds", plan_s_},
                {"compress_seconds", compress_s_},
                {"estimated_peak_bytes", footprint_.peak_bytes},
                {"peak_memory_bytes", peak_rss_bytes()},
                {"warnings", warnings_},
                {"auto", auto_json_},
                {"devices", devices}});
    return;
  }
  std::printf(
      "%s: %s transfer, %zu vertices x %u channel(s) x %u x %u, %llu rays in %.2f s "
      "(%.2f Mrays/s; rays %.2f s, integration %.2f s thread time), %ju bytes\n",
      o_.out.c_str(), to_string(bo.kind), stats.vertices, file.header.channels, file.header.rows(),
      file.header.cols(), static_cast<unsigned long long>(stats.rays), stats.seconds, rps * 1e-6,
      stats.ray_seconds, stats.integrate_seconds, static_cast<std::uintmax_t>(bytes));
  for (const auto& d : stats.devices)
    std::printf("  device %s: %zu batches, %zu vertices\n", d.name.c_str(), d.batches, d.vertices);
  if (stats.levels.size() > 1) {
    std::printf("  rays per vertex:");
    for (const auto& l : stats.levels) std::printf(" %zu x %d", l.vertices, l.rays);
    std::printf(" (mean %.1f)\n", ray_sum / static_cast<double>(stats.vertices));
  }
  if (!compression_.is_null())
    std::printf(
        "  compressed: %zu clusters, mean n' %.2f, relative squared error %.3g "
        "(target %.3g)\n",
        compression_["clusters"].get<std::size_t>(), compression_["average_pca"].get<double>(),
        compression_["relative_error"].get<double>(), compression_["target"].get<double>());
}

}  // namespace

void register_bake(CLI::App& app) {
  auto* cmd = app.add_subcommand("bake", "Bake per-vertex transfer vectors or matrices");
  auto o = std::make_shared<BakeCommandOptions>();
  cmd->add_option("MESH", o->mesh, "Mesh file: OBJ, PLY, OFF, STL, glTF (.gltf, .glb)")->required();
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
                  "lambert, phong:EXPONENT, ward:ALPHA, ward:ALPHA_X,ALPHA_Y, or "
                  "subsurface:PRESET|SIGMA_S,SIGMA_A,ETA|SR,SG,SB,AR,AG,AB,ETA[+phong:N|+ward:A] "
                  "(presets: apple, chicken1, chicken2, cream, ketchup, marble, potato, "
                  "skimmilk, skin (skin1), skin2, wholemilk; docs/subsurface.md)")
      ->capture_default_str();
  cmd->add_option("--scale", o->scale,
                  "Scene units per millimetre, for a subsurface preset's mm^-1 coefficients")
      ->capture_default_str();
  cmd->add_option("--albedo", o->albedo, "RGB reflectance R,G,B in [0, 1] (or one value)")
      ->capture_default_str();
  cmd->add_option("--albedo-from", o->albedo_from,
                  "Per-vertex albedo: vertex-colours (PLY, OBJ), texture:FILE (PNG, JPEG: sRGB; "
                  "EXR: linear; sampled over each vertex's one-ring through the mesh's UVs), "
                  "none (--albedo for all), or auto: the file's colours, else its OBJ "
                  "material's texture, else none (docs/bake.md)")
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
  cmd->add_flag("--flip", o->flip,
                "Reverse every face's winding (and so the normals) before baking: for a mesh "
                "whose faces face inward (prt bake warns when they seem to)");
  add_memory_limit_option(cmd, o->memory_limit);
  cmd->add_flag("--json", o->json, "Print a JSON summary on stdout");
  cmd->add_flag("-q,--quiet", o->quiet, "No progress bar or status lines (warnings still print)");
  cmd->callback([o, cmd] {
    BakeJob job;
    try {
      BakeCommand(*o, *cmd, job).run();
    } catch (...) {
      job.fail(std::current_exception());
    }
  });
}

}  // namespace prt::cli

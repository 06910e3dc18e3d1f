// prt reference FILE.cpca: the end-to-end error of a PRT result (bake, then CPCA, then
// evaluation) against the independent reference integrator (host/bake/reference.h), per sample
// vertex and as a summary, split into its parts:
//   total        |CPCA radiance - reference under the full environment|
//   uncompressed |uncompressed transfer's radiance - reference|: SH truncation of the transfer
//                and the bake's sampling (needs a file written with --keep-uncompressed)
//   compression  |CPCA - uncompressed|
//   lighting     |reference under the SH-projected environment - reference under the full
//                one|: what the lighting order (and the --window, when one is given) loses
// Each as a relative RMS over the samples (host/pipeline/measure.h). The file's header gives the
// material, albedo, bounces, shadows and up axis the reference uses; both sides see the
// environment turned onto that axis (lighting::scene_lighting, reference_environment), as the
// renderer shows it.
//
// The references under the full and the SH-projected environment share their paths
// (reference_radiance_pair, the full environment's distribution drawing the environment
// samples), so `lighting` comes with its own error bar, that of the per-path difference, not the
// two references' independent noises.
//
// NOISE: beside each part that involves the reference, the reference's own relative standard
// error in that part's units (total, uncompressed: sqrt(sum |se|^2 / sum |ref|^2) of the full
// reference; transfer only: that of the SH reference; lighting: that of the difference,
// relative to the full reference). A part whose noise exceeds kNoiseFraction of its value is not
// resolved by the reference: warned on stderr ("warning: ...") and in the JSON `warnings`
// array.
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "host/core/brdf.h"
#include "host/cli/commands.h"
#include "host/pipeline/measure.h"
#include "host/cli/render_options.h"
#include "host/cpca/cpca.h"
#include "host/io/cpca_file.h"
#include "host/core/error.h"
#include "host/bake/reference.h"
#include "host/core/sh_projection.h"
#include "host/lighting/environment.h"
#include "render/cpu/shading.h"

namespace prt::cli {

using namespace prt::pipeline;  // the planners and the measurement (host/pipeline)

namespace {

// A part is resolved when the reference's noise is at most this fraction of it: a noise of 1/3
// adds sqrt(1 + 1/9) - 1 = 5% to a relative RMS (independent errors add in quadrature).
constexpr double kNoiseFraction = 1.0 / 3.0;

// sqrt(sum |se_i|^2 / sum |norm_i|^2), 0 for an all-zero norm.
double noise_of(const std::vector<Eigen::Vector3d>& se, const std::vector<Eigen::Vector3d>& norm) {
  double n = 0, d = 0;
  for (std::size_t i = 0; i < se.size(); ++i) {
    n += se[i].squaredNorm();
    d += norm[i].squaredNorm();
  }
  return d > 0 ? std::sqrt(n / d) : 0.0;
}

// The options of `prt reference`.
struct ReferenceCommandOptions {
  std::string in, env, up, window = "none";
  std::size_t vertices = 64, samples = 65536;
  std::uint64_t seed = 1;
  std::optional<std::uint64_t> reference_seed;
  bool json = false, per_vertex = false, no_env_sampling = false;
};
// A part of the error and the reference's noise in its units.
struct Part {
  const char* name;
  double value, noise;
};

// One `prt reference`: the file and its scene, the reference at the sample pairs, the PRT
// side's radiance there, the parts and their noise, then the report.
class ReferenceCommand {
 public:
  explicit ReferenceCommand(const ReferenceCommandOptions& o);
  void run() {
    trace_reference();
    prt_side();
    figures();
    if (o_.per_vertex && !o_.json) print_per_vertex();
    if (o_.json)
      print_json_report();
    else
      print_text();
  }

 private:
  void trace_reference();
  void prt_side();
  void figures();
  void print_per_vertex() const;
  void print_json_report() const;
  void print_text() const;

  const ReferenceCommandOptions& o_;
  sh::Window window_;
  CpcaFile file_;
  char up_;
  lighting::Environment env_;
  int order_;
  lighting::Lighting l_;  // as the renderer applies it: turned onto the up axis, windowed
  ReferenceOptions ro_;
  Samples s_;
  std::optional<ReferencePair> pair_;
  std::vector<Eigen::Vector3d> cpca_rad_, raw_rad_;
  bool have_raw_ = false;
  double total_ = 0, lighting_ = 0, noise_ = 0, noise_sh_ = 0, noise_lighting_ = 0;
  double uncompressed_ = NAN, compression_ = NAN, transfer_only_ = 0;
  std::vector<std::string> warnings_;
};

ReferenceCommand::ReferenceCommand(const ReferenceCommandOptions& o) : o_(o) {
  if (o.vertices < 1) throw InputError("--vertices", "must be at least 1");
  if (o.samples < 1) throw InputError("--samples", "must be at least 1");
  if (!o.up.empty()) parse_up(o.up);
  window_ = sh::parse_window(o.window);
  file_ = read_cpca(o.in);
  up_ = resolve_up(o.up, file_.header.up, o.in);
  if (file_.header.kind == TransferKind::Incident)
    throw InputError(o.in,
                     "transferred-incident files are not evaluated (exit or diffuse "
                     "only)");
  if (file_.mesh.positions.empty()) throw InputError(o.in, "the mesh has no vertices");
  if (o.vertices > file_.mesh.positions.size())
    throw InputError("--vertices", std::to_string(o.vertices) + " is more than the " +
                                       std::to_string(file_.mesh.positions.size()) +
                                       " vertices of " + o.in);
  env_ = o.env.empty() ? lighting::builtin_environment() : lighting::load_environment(o.env);
  order_ = static_cast<int>(file_.header.light_order);
  l_ = lighting::scene_lighting(env_, order_, up_, window_);
  // What the reference integrates: the bake's material, albedo, bounces and shadows.
  const render::UnshadowedTransfer u = render::unshadowed_transfer(file_);  // parses albedo
  ro_ = scene_reference_options(
      parse_material(file_.header.material, Eigen::Vector3f(static_cast<float>(u.albedo[0]),
                                                            static_cast<float>(u.albedo[1]),
                                                            static_cast<float>(u.albedo[2]))),
      static_cast<int>(file_.header.bounces), file_.header.shadows, o.samples,
      o.reference_seed ? *o.reference_seed : o.seed + kReferencePathSeedOffset);
  ro_.env_sampling = !o.no_env_sampling;
  const bool glossy = file_.header.kind == TransferKind::Exit;
  s_ = pick_samples(file_.mesh, o.vertices, glossy, o.seed, up_);
}

// Both lights along the same paths (reference_radiance_pair): `lighting` gets its own error
// bar, and the rays are traced once.
void ReferenceCommand::trace_reference() {
  const Environment full = reference_environment(env_, up_);
  pair_ = reference_radiance_pair(file_.mesh, s_.vertices, s_.views, full, lighting_environment(l_),
                                  ro_);
}

// The PRT side: CPCA, and the uncompressed transfer when the file holds it.
void ReferenceCommand::prt_side() {
  BakeHeader bh;
  bh.kind = file_.header.kind;
  bh.channels = file_.header.channels;
  bh.light_order = file_.header.light_order;
  bh.exit_order = file_.header.exit_order;
  const std::size_t dims = file_.header.dims();
  std::vector<float> x(dims);
  have_raw_ = file_.header.has_reference;
  for (std::size_t i = 0; i < s_.vertices.size(); ++i) {
    cpca::reconstruct(file_.model, s_.vertices[i], x.data());
    cpca_rad_.push_back(prt_radiance(bh, file_.mesh, s_.vertices[i], x.data(), s_.views[i], l_));
    if (have_raw_)
      raw_rad_.push_back(prt_radiance(bh, file_.mesh, s_.vertices[i],
                                      &file_.reference[s_.vertices[i] * dims], s_.views[i], l_));
  }
}

// The parts, their noise, and a warning for each part the reference's noise can hide
// (compression involves no reference).
void ReferenceCommand::figures() {
  const ReferenceResult& ref = pair_->first;
  const std::vector<Eigen::Vector3d>& ref_sh = pair_->second.radiance;
  total_ = relative_rms(cpca_rad_, ref.radiance);
  lighting_ = relative_rms(ref_sh, ref.radiance);
  noise_ = relative_noise(ref);
  noise_sh_ = relative_noise(pair_->second);
  noise_lighting_ = noise_of(pair_->difference.std_error, ref.radiance);
  if (have_raw_) {
    uncompressed_ = relative_rms(raw_rad_, ref.radiance);
    compression_ = relative_rms(cpca_rad_, raw_rad_);
  }
  transfer_only_ = relative_rms(cpca_rad_, ref_sh);
  std::vector<Part> parts = {{"total", total_, noise_},
                             {"transfer_only", transfer_only_, noise_sh_},
                             {"lighting", lighting_, noise_lighting_}};
  if (have_raw_) parts.push_back({"uncompressed", uncompressed_, noise_});
  for (const Part& p : parts)
    if (p.noise > kNoiseFraction * p.value) {
      char buf[320];
      std::snprintf(buf, sizeof buf,
                    "the reference's own noise %.2e is more than 1/3 of the %s error %.2e: "
                    "that figure is not resolved (raise --samples%s)",
                    p.noise, p.name, p.value,
                    o_.no_env_sampling ? ", or drop --no-env-sampling" : "");
      warnings_.emplace_back(buf);
    }
  for (const std::string& w : warnings_) std::fprintf(stderr, "warning: %s\n", w.c_str());
}

void ReferenceCommand::print_per_vertex() const {
  const ReferenceResult& ref = pair_->first;
  std::printf("| vertex | view | reference RGB | CPCA RGB | uncompressed RGB |\n");
  std::printf("|---:|---|---|---|---|\n");
  for (std::size_t i = 0; i < s_.vertices.size(); ++i) {
    std::printf("| %u | (%.3f, %.3f, %.3f) | %.4f %.4f %.4f | %.4f %.4f %.4f |", s_.vertices[i],
                s_.views[i].x(), s_.views[i].y(), s_.views[i].z(), ref.radiance[i].x(),
                ref.radiance[i].y(), ref.radiance[i].z(), cpca_rad_[i].x(), cpca_rad_[i].y(),
                cpca_rad_[i].z());
    if (have_raw_)
      std::printf(" %.4f %.4f %.4f |\n", raw_rad_[i].x(), raw_rad_[i].y(), raw_rad_[i].z());
    else
      std::printf(" n/a |\n");
  }
}

void ReferenceCommand::print_json_report() const {
  const ReferenceResult& ref = pair_->first;
  nlohmann::json per = nlohmann::json::array();
  for (std::size_t i = 0; i < s_.vertices.size(); ++i) {
    nlohmann::json v = {
        {"vertex", s_.vertices[i]},
        {"view", {s_.views[i].x(), s_.views[i].y(), s_.views[i].z()}},
        {"reference", {ref.radiance[i].x(), ref.radiance[i].y(), ref.radiance[i].z()}},
        {"reference_std_error", {ref.std_error[i].x(), ref.std_error[i].y(), ref.std_error[i].z()}},
        {"cpca", {cpca_rad_[i].x(), cpca_rad_[i].y(), cpca_rad_[i].z()}}};
    if (have_raw_) v["uncompressed"] = {raw_rad_[i].x(), raw_rad_[i].y(), raw_rad_[i].z()};
    per.push_back(v);
  }
  nlohmann::json j = {
      {"file", o_.in},
      {"environment", env_.name},
      {"up", std::string(1, up_)},
      {"window", sh::to_string(window_)},
      {"samples", o_.samples},
      {"vertices", s_.vertices.size()},
      {"reference_rays", ref.rays},
      {"reference_seconds", ref.seconds},
      {"reference_seed", ro_.seed},
      {"env_sampling", ro_.env_sampling},
      {"reference_relative_std_error", noise_},
      {"reference_noise",
       {{"total", noise_}, {"transfer_only", noise_sh_}, {"lighting", noise_lighting_}}},
      {"warnings", warnings_},
      {"total", total_},
      {"transfer_only", transfer_only_},
      {"lighting", lighting_},
      {"per_vertex", per}};
  j["uncompressed"] = have_raw_ ? nlohmann::json(uncompressed_) : nlohmann::json(nullptr);
  j["reference_noise"]["uncompressed"] =
      have_raw_ ? nlohmann::json(noise_) : nlohmann::json(nullptr);
  j["compression"] = have_raw_ ? nlohmann::json(compression_) : nlohmann::json(nullptr);
  print_json(j);
}

void ReferenceCommand::print_text() const {
  std::printf(
      "%s against the reference (%zu sample vertices x %zu paths, %s, up %c, window "
      "%s, %.1f s%s):\n",
      o_.in.c_str(), s_.vertices.size(), o_.samples, env_.name.c_str(), up_, sh::to_string(window_),
      pair_->first.seconds, ro_.env_sampling ? "" : ", BRDF sampling only");
  std::printf(
      "  total (CPCA vs reference, full environment)      %.3e"
      "  (reference noise %.1e)\n",
      total_, noise_);
  std::printf(
      "  transfer only (CPCA vs reference, SH lighting)   %.3e"
      "  (reference noise %.1e)\n",
      transfer_only_, noise_sh_);
  if (have_raw_) {
    std::printf(
        "  uncompressed transfer vs reference               %.3e"
        "  (reference noise %.1e)\n",
        uncompressed_, noise_);
    std::printf("  compression (CPCA vs uncompressed)               %.3e\n", compression_);
  } else {
    std::printf("  uncompressed, compression: n/a (compress with --keep-uncompressed)\n");
  }
  std::printf(
      "  lighting order %d (SH lighting vs full, reference) %.3e"
      "  (reference noise %.1e)\n",
      order_, lighting_, noise_lighting_);
  std::printf("  reference's own relative standard error          %.3e\n", noise_);
}

}  // namespace

void register_reference(CLI::App& app) {
  auto* cmd =
      app.add_subcommand("reference",
                         "End-to-end error of a compressed file against an independent Monte Carlo "
                         "reference, split into transfer, compression and lighting parts");

  auto o = std::make_shared<ReferenceCommandOptions>();
  cmd->add_option("FILE", o->in, "Compressed file (.cpca)")->required();
  cmd->add_option("--env", o->env, "Environment map (default: the built-in sky)");
  cmd->add_option("--vertices", o->vertices, "Sample vertices")->capture_default_str();
  cmd->add_option("--samples", o->samples, "Reference paths per sample vertex")
      ->capture_default_str();
  cmd->add_option("--seed", o->seed, "Seed of the samples and the reference")
      ->capture_default_str();
  cmd->add_option("--reference-seed", o->reference_seed,
                  "Seed of the reference's paths alone (default: --seed + 17); two values give "
                  "independent estimates at the same vertices");
  cmd->add_flag("--no-env-sampling", o->no_env_sampling,
                "Sample the BRDF only (no environment importance sampling): for comparison");
  cmd->add_option("--up", o->up, "The scene's up axis (default: the one the file records)");
  cmd->add_option("--window", o->window,
                  "Ringing window on the PRT side's lighting (none, hanning, lanczos); the "
                  "reference keeps the full environment")
      ->capture_default_str();
  cmd->add_flag("--per-vertex", o->per_vertex, "Print one line per sample vertex too");
  cmd->add_flag("--json", o->json, "Print the figures as JSON on stdout");
  cmd->callback([o] { ReferenceCommand(*o).run(); });
}

}  // namespace prt::cli

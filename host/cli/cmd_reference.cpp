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

}  // namespace

void register_reference(CLI::App& app) {
  auto* cmd =
      app.add_subcommand("reference",
                         "End-to-end error of a compressed file against an independent Monte Carlo "
                         "reference, split into transfer, compression and lighting parts");
  struct Opts {
    std::string in, env, up, window = "none";
    std::size_t vertices = 64, samples = 65536;
    std::uint64_t seed = 1;
    std::optional<std::uint64_t> reference_seed;
    bool json = false, per_vertex = false, no_env_sampling = false;
  };
  auto o = std::make_shared<Opts>();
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
  cmd->callback([o] {
    if (o->vertices < 1) throw InputError("--vertices", "must be at least 1");
    if (o->samples < 1) throw InputError("--samples", "must be at least 1");
    if (!o->up.empty()) parse_up(o->up);
    const sh::Window window = sh::parse_window(o->window);
    const CpcaFile file = read_cpca(o->in);
    const char up = resolve_up(o->up, file.header.up, o->in, false);
    if (file.header.kind == TransferKind::Incident)
      throw InputError(o->in,
                       "transferred-incident files are not evaluated (exit or diffuse "
                       "only)");
    if (file.mesh.positions.empty()) throw InputError(o->in, "the mesh has no vertices");
    const lighting::Environment env =
        o->env.empty() ? lighting::builtin_environment() : lighting::load_environment(o->env);
    const int order = static_cast<int>(file.header.light_order);
    // The lighting as the renderer applies it: turned onto the up axis, windowed.
    const lighting::Lighting l = lighting::scene_lighting(env, order, up, window);

    // What the reference integrates: the bake's material, albedo, bounces and shadows.
    const render::UnshadowedTransfer u = render::unshadowed_transfer(file);  // parses albedo
    ReferenceOptions ro;
    ro.material =
        parse_material(file.header.material, Eigen::Vector3f(static_cast<float>(u.albedo[0]),
                                                             static_cast<float>(u.albedo[1]),
                                                             static_cast<float>(u.albedo[2])));
    ro.bounces = static_cast<int>(file.header.bounces);
    ro.shadows = file.header.shadows;
    ro.samples = o->samples;
    ro.seed = o->reference_seed ? *o->reference_seed : o->seed + 17;
    ro.env_sampling = !o->no_env_sampling;
    const bool glossy = file.header.kind == TransferKind::Exit;
    const Samples s = pick_samples(file.mesh, o->vertices, glossy, o->seed, up);

    const Environment full = reference_environment(env, up);
    // Both lights along the same paths (reference_radiance_pair): `lighting` gets its own
    // error bar, and the rays are traced once.
    const ReferencePair pair =
        reference_radiance_pair(file.mesh, s.vertices, s.views, full, lighting_environment(l), ro);
    const ReferenceResult& ref = pair.first;
    const std::vector<Eigen::Vector3d>& ref_sh = pair.second.radiance;

    // The PRT side: CPCA, and the uncompressed transfer when the file holds it.
    BakeHeader bh;
    bh.kind = file.header.kind;
    bh.channels = file.header.channels;
    bh.light_order = file.header.light_order;
    bh.exit_order = file.header.exit_order;
    const std::size_t dims = file.header.dims();
    std::vector<float> x(dims);
    std::vector<Eigen::Vector3d> cpca_rad, raw_rad;
    for (std::size_t i = 0; i < s.vertices.size(); ++i) {
      cpca::reconstruct(file.model, s.vertices[i], x.data());
      cpca_rad.push_back(prt_radiance(bh, file.mesh, s.vertices[i], x.data(), s.views[i], l));
      if (file.header.has_reference)
        raw_rad.push_back(prt_radiance(bh, file.mesh, s.vertices[i],
                                       &file.reference[s.vertices[i] * dims], s.views[i], l));
    }
    const double total = relative_rms(cpca_rad, ref.radiance);
    const double lighting = relative_rms(ref_sh, ref.radiance);
    const double noise = relative_noise(ref);
    const double noise_sh = relative_noise(pair.second);
    const double noise_lighting = noise_of(pair.difference.std_error, ref.radiance);
    const bool have_raw = file.header.has_reference;
    const double uncompressed = have_raw ? relative_rms(raw_rad, ref.radiance) : NAN;
    const double compression = have_raw ? relative_rms(cpca_rad, raw_rad) : NAN;
    const double transfer_only = relative_rms(cpca_rad, ref_sh);

    // The parts the reference's noise can hide (compression involves no reference).
    struct Part {
      const char* name;
      double value, noise;
    };
    std::vector<Part> parts = {{"total", total, noise},
                               {"transfer_only", transfer_only, noise_sh},
                               {"lighting", lighting, noise_lighting}};
    if (have_raw) parts.push_back({"uncompressed", uncompressed, noise});
    std::vector<std::string> warnings;
    for (const Part& p : parts)
      if (p.noise > kNoiseFraction * p.value) {
        char buf[320];
        std::snprintf(buf, sizeof buf,
                      "the reference's own noise %.2e is more than 1/3 of the %s error %.2e: "
                      "that figure is not resolved (raise --samples%s)",
                      p.noise, p.name, p.value,
                      o->no_env_sampling ? ", or drop --no-env-sampling" : "");
        warnings.emplace_back(buf);
      }
    for (const std::string& w : warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());

    if (o->per_vertex && !o->json) {
      std::printf("| vertex | view | reference RGB | CPCA RGB | uncompressed RGB |\n");
      std::printf("|---:|---|---|---|---|\n");
      for (std::size_t i = 0; i < s.vertices.size(); ++i) {
        std::printf("| %u | (%.3f, %.3f, %.3f) | %.4f %.4f %.4f | %.4f %.4f %.4f |", s.vertices[i],
                    s.views[i].x(), s.views[i].y(), s.views[i].z(), ref.radiance[i].x(),
                    ref.radiance[i].y(), ref.radiance[i].z(), cpca_rad[i].x(), cpca_rad[i].y(),
                    cpca_rad[i].z());
        if (have_raw)
          std::printf(" %.4f %.4f %.4f |\n", raw_rad[i].x(), raw_rad[i].y(), raw_rad[i].z());
        else
          std::printf(" n/a |\n");
      }
    }
    if (o->json) {
      nlohmann::json per = nlohmann::json::array();
      for (std::size_t i = 0; i < s.vertices.size(); ++i) {
        nlohmann::json v = {
            {"vertex", s.vertices[i]},
            {"view", {s.views[i].x(), s.views[i].y(), s.views[i].z()}},
            {"reference", {ref.radiance[i].x(), ref.radiance[i].y(), ref.radiance[i].z()}},
            {"reference_std_error",
             {ref.std_error[i].x(), ref.std_error[i].y(), ref.std_error[i].z()}},
            {"cpca", {cpca_rad[i].x(), cpca_rad[i].y(), cpca_rad[i].z()}}};
        if (have_raw) v["uncompressed"] = {raw_rad[i].x(), raw_rad[i].y(), raw_rad[i].z()};
        per.push_back(v);
      }
      nlohmann::json j = {
          {"file", o->in},
          {"environment", env.name},
          {"up", std::string(1, up)},
          {"window", sh::to_string(window)},
          {"samples", o->samples},
          {"vertices", s.vertices.size()},
          {"reference_rays", ref.rays},
          {"reference_seconds", ref.seconds},
          {"reference_seed", ro.seed},
          {"env_sampling", ro.env_sampling},
          {"reference_relative_std_error", noise},
          {"reference_noise",
           {{"total", noise}, {"transfer_only", noise_sh}, {"lighting", noise_lighting}}},
          {"warnings", warnings},
          {"total", total},
          {"transfer_only", transfer_only},
          {"lighting", lighting},
          {"per_vertex", per}};
      j["uncompressed"] = have_raw ? nlohmann::json(uncompressed) : nlohmann::json(nullptr);
      j["reference_noise"]["uncompressed"] =
          have_raw ? nlohmann::json(noise) : nlohmann::json(nullptr);
      j["compression"] = have_raw ? nlohmann::json(compression) : nlohmann::json(nullptr);
      print_json(j);
      return;
    }
    std::printf(
        "%s against the reference (%zu sample vertices x %zu paths, %s, up %c, window "
        "%s, %.1f s%s):\n",
        o->in.c_str(), s.vertices.size(), o->samples, env.name.c_str(), up, sh::to_string(window),
        ref.seconds, ro.env_sampling ? "" : ", BRDF sampling only");
    std::printf(
        "  total (CPCA vs reference, full environment)      %.3e"
        "  (reference noise %.1e)\n",
        total, noise);
    std::printf(
        "  transfer only (CPCA vs reference, SH lighting)   %.3e"
        "  (reference noise %.1e)\n",
        transfer_only, noise_sh);
    if (have_raw) {
      std::printf(
          "  uncompressed transfer vs reference               %.3e"
          "  (reference noise %.1e)\n",
          uncompressed, noise);
      std::printf("  compression (CPCA vs uncompressed)               %.3e\n", compression);
    } else {
      std::printf("  uncompressed, compression: n/a (compress with --keep-uncompressed)\n");
    }
    std::printf(
        "  lighting order %d (SH lighting vs full, reference) %.3e"
        "  (reference noise %.1e)\n",
        order, lighting, noise_lighting);
    std::printf("  reference's own relative standard error          %.3e\n", noise);
  });
}

}  // namespace prt::cli

// prt reference FILE.cpca: the end-to-end error of a PRT result (bake, then CPCA, then
// evaluation) against the independent reference integrator (host/reference.h), per sample
// vertex and as a summary, split into its parts:
//   total        |CPCA radiance - reference under the full environment|
//   uncompressed |uncompressed transfer's radiance - reference|: SH truncation of the transfer
//                and the bake's sampling (needs a file written with --keep-uncompressed)
//   compression  |CPCA - uncompressed|
//   lighting     |reference under the SH-projected environment - reference under the full
//                one|: what the lighting order (and the --window, when one is given) loses
// Each as a relative RMS over the samples (host/cli/measure.h); the reference's own Monte Carlo
// error is reported beside them. The file's header gives the material, albedo, bounces, shadows
// and up axis the reference uses; both sides see the environment turned onto that axis
// (render::scene_lighting, reference_environment), as the renderer shows it.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "host/brdf.h"
#include "host/cli/commands.h"
#include "host/cli/measure.h"
#include "host/cli/render_options.h"
#include "host/cpca.h"
#include "host/cpca_file.h"
#include "host/error.h"
#include "host/reference.h"
#include "host/sh_projection.h"
#include "render/environment.h"
#include "render/shading.h"

namespace prt::cli {

void register_reference(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "reference", "End-to-end error of a compressed file against an independent Monte Carlo "
                   "reference, split into transfer, compression and lighting parts");
  struct Opts {
    std::string in, env, up, window = "none";
    std::size_t vertices = 64, samples = 65536;
    std::uint64_t seed = 1;
    bool json = false, per_vertex = false;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("FILE", o->in, "Compressed file (.cpca)")->required();
  cmd->add_option("--env", o->env, "Environment map (default: the built-in sky)");
  cmd->add_option("--vertices", o->vertices, "Sample vertices")->capture_default_str();
  cmd->add_option("--samples", o->samples, "Reference paths per sample vertex")
      ->capture_default_str();
  cmd->add_option("--seed", o->seed, "Seed of the samples and the reference")
      ->capture_default_str();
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
      throw InputError(o->in, "transferred-incident files are not evaluated (exit or diffuse "
                              "only)");
    if (file.mesh.positions.empty()) throw InputError(o->in, "the mesh has no vertices");
    const render::Environment env =
        o->env.empty() ? render::builtin_environment() : render::load_environment(o->env);
    const int order = static_cast<int>(file.header.light_order);
    // The lighting as the renderer applies it: turned onto the up axis, windowed.
    const render::Lighting l = render::scene_lighting(env, order, up, window);

    // What the reference integrates: the bake's material, albedo, bounces and shadows.
    const render::UnshadowedTransfer u = render::unshadowed_transfer(file);  // parses albedo
    ReferenceOptions ro;
    ro.material = parse_material(
        file.header.material,
        Eigen::Vector3f(static_cast<float>(u.albedo[0]), static_cast<float>(u.albedo[1]),
                        static_cast<float>(u.albedo[2])));
    ro.bounces = static_cast<int>(file.header.bounces);
    ro.shadows = file.header.shadows;
    ro.samples = o->samples;
    ro.seed = o->seed + 17;
    const bool glossy = file.header.kind == TransferKind::Exit;
    const Samples s = pick_samples(file.mesh, o->vertices, glossy, o->seed);

    const Environment full = reference_environment(env, up);
    Eigen::MatrixX3d coeffs(order * order, 3);
    for (int c = 0; c < 3; ++c)
      for (int j = 0; j < order * order; ++j)
        coeffs(j, c) = l.rgb[static_cast<std::size_t>(c * order * order + j)];
    const ReferenceResult ref = reference_radiance(file.mesh, s.vertices, s.views, full, ro);
    const ReferenceResult ref_sh =
        reference_radiance(file.mesh, s.vertices, s.views, sh_environment(order, coeffs), ro);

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
    const double lighting = relative_rms(ref_sh.radiance, ref.radiance);
    const double noise = relative_noise(ref);
    const bool have_raw = file.header.has_reference;
    const double uncompressed = have_raw ? relative_rms(raw_rad, ref.radiance) : NAN;
    const double compression = have_raw ? relative_rms(cpca_rad, raw_rad) : NAN;
    const double transfer_only = relative_rms(cpca_rad, ref_sh.radiance);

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
        nlohmann::json v = {{"vertex", s.vertices[i]},
                            {"view", {s.views[i].x(), s.views[i].y(), s.views[i].z()}},
                            {"reference", {ref.radiance[i].x(), ref.radiance[i].y(),
                                           ref.radiance[i].z()}},
                            {"reference_std_error", {ref.std_error[i].x(), ref.std_error[i].y(),
                                                     ref.std_error[i].z()}},
                            {"cpca", {cpca_rad[i].x(), cpca_rad[i].y(), cpca_rad[i].z()}}};
        if (have_raw) v["uncompressed"] = {raw_rad[i].x(), raw_rad[i].y(), raw_rad[i].z()};
        per.push_back(v);
      }
      nlohmann::json j = {{"file", o->in},
                          {"environment", env.name},
                          {"up", std::string(1, up)},
                          {"window", sh::to_string(window)},
                          {"samples", o->samples},
                          {"vertices", s.vertices.size()},
                          {"reference_rays", ref.rays + ref_sh.rays},
                          {"reference_seconds", ref.seconds + ref_sh.seconds},
                          {"reference_relative_std_error", noise},
                          {"total", total},
                          {"transfer_only", transfer_only},
                          {"lighting", lighting},
                          {"per_vertex", per}};
      j["uncompressed"] = have_raw ? nlohmann::json(uncompressed) : nlohmann::json(nullptr);
      j["compression"] = have_raw ? nlohmann::json(compression) : nlohmann::json(nullptr);
      print_json(j);
      return;
    }
    std::printf("%s against the reference (%zu sample vertices x %zu paths, %s, up %c, window "
                "%s, %.1f s):\n",
                o->in.c_str(), s.vertices.size(), o->samples, env.name.c_str(), up,
                sh::to_string(window), ref.seconds + ref_sh.seconds);
    std::printf("  total (CPCA vs reference, full environment)      %.3e\n", total);
    std::printf("  transfer only (CPCA vs reference, SH lighting)   %.3e\n", transfer_only);
    if (have_raw) {
      std::printf("  uncompressed transfer vs reference               %.3e\n", uncompressed);
      std::printf("  compression (CPCA vs uncompressed)               %.3e\n", compression);
    } else {
      std::printf("  uncompressed, compression: n/a (compress with --keep-uncompressed)\n");
    }
    std::printf("  lighting order %d (SH lighting vs full, reference) %.3e\n", order, lighting);
    std::printf("  reference's own relative standard error          %.3e\n", noise);
  });
}

}  // namespace prt::cli

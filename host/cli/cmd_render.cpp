// prt render FILE.cpca --out IMAGE.png: one headless frame of the renderer (render/gl/scene.h)
// written as a PNG, with the frame's timings as JSON; and prt bench render FILE.cpca: the
// renderer benchmark of docs/render.md (frame time and its split per mode, median of N frames).
// Both need an X display (a hidden GLFW window): run them under xvfb-run without a screen.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "host/cli/commands.h"
#include "host/cli/option_checks.h"
#include "host/core/brdf.h"
#include "host/cli/render_options.h"
#include "host/io/cpca_file.h"
#include "host/io/image_io.h"
#include "host/core/error.h"
#include "host/core/sh_projection.h"
#include "host/lighting/environment.h"
#include "render/gl/gl_context.h"
#include "render/gl/gl_renderer.h"
#include "render/gl/scene.h"
#include "render/cpu/shading.h"
#include "render/cpu/false_colour.h"
#include "render/cpu/tonemap.h"

namespace prt::cli {
namespace {

Eigen::Matrix3d parse_light(const std::string& text, char up) {
  const Eigen::Vector2d v = parse_light_rotation(text);
  return gl::light_rotation(v[0], v[1], up);
}

void check_size(int width, int height) {
  if (width < 1 || height < 1 || width > 16384 || height > 16384)
    throw InputError("--width/--height", "image size " + std::to_string(width) + " x " +
                                             std::to_string(height) + " is outside 1..16384");
}

lighting::Environment load_env(const std::string& path) {
  return path.empty() ? lighting::builtin_environment() : lighting::load_environment(path);
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Renders `frames` frames of `settings` (before(i), when set, runs ahead of frame i, e.g. to turn
// the light in the caller's settings)
// and returns the last frame's stats with frame_ms, cpu_constants_ms and gpu_draw_ms replaced by
// their medians over the frames; the last image goes to *image when non-null.
gl::FrameStats median_frames(gl::Scene& scene, const gl::FrameSettings& settings, int width,
                             int height, int frames, const std::function<void(int)>& before,
                             render::Rgb8Image* image) {
  std::vector<double> frame, cpu, gpu;
  gl::FrameStats stats;
  for (int i = 0; i < frames; ++i) {
    if (before) before(i);
    render::Rgb8Image img = scene.render_image(settings, width, height, &stats);
    if (image) *image = std::move(img);
    frame.push_back(stats.frame_ms);
    cpu.push_back(stats.cpu_constants_ms);
    gpu.push_back(stats.gpu_draw_ms);
  }
  stats.frame_ms = median(frame);
  stats.cpu_constants_ms = median(cpu);
  stats.gpu_draw_ms = median(gpu);
  return stats;
}

// The run-time material of an incident file (--material, else the bake's); for other kinds
// none, and --material is an error naming the kind (render::incident_material).
std::optional<Material> runtime_material(const CpcaFile& file, const std::string& spec) {
  if (file.header.kind != TransferKind::Incident && spec.empty()) return std::nullopt;
  return render::incident_material(file, spec);
}

constexpr const char* kMaterialHelp =
    "Transferred-incident files only (an error for other kinds): the BRDF applied at run "
    "time, lambert or phong:EXPONENT, with the file's albedo (default: the bake's material)";

double mean_pca(const CpcaFile& f) {
  if (f.model.points == 0) return 0;
  double sum = 0;
  for (std::uint32_t k : f.model.assignment) sum += f.model.pca_count[k];
  return sum / static_cast<double>(f.model.points);
}

nlohmann::json stats_json(const gl::FrameStats& s) {
  return {{"width", s.width},
          {"height", s.height},
          {"frame_ms", s.frame_ms},
          {"cpu_constants_ms", s.cpu_constants_ms},
          {"gpu_draw_ms", s.gpu_draw_ms},
          {"gpu_query_ms", s.gpu_query_ms},
          {"draws", s.draws},
          {"overdraw", s.overdraw},
          {"triangles_drawn", s.triangles_drawn}};
}

}  // namespace

void register_render(CLI::App& app) {
  auto* cmd =
      app.add_subcommand("render",
                         "Render a compressed file (.cpca) to a PNG, headless (needs an X display: "
                         "use xvfb-run without a screen)");
  struct Opts {
    std::string in, env, out, camera = "30,20,3.2,40", light = "0,0", mode = "multipass", up,
                              window = "none", material;
    int width = 1280, height = 720, frames = 1;
    float exposure = 0;
    std::string tonemap = "none";
    bool no_background = false, json = false, quiet = false;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("FILE", o->in, "Compressed file (.cpca) from prt compress")->required();
  cmd->add_option("--env", o->env,
                  "Environment map, equirectangular EXR or .hdr (default: "
                  "the built-in sky)");
  cmd->add_option("-o,--out", o->out,
                  "Output image, written atomically: .png (8-bit sRGB) or .exr (linear half "
                  "float, the exposure applied, no tone curve)")
      ->required();
  cmd->add_option("--width", o->width, "Image width in pixels")->capture_default_str();
  cmd->add_option("--height", o->height, "Image height in pixels")->capture_default_str();
  cmd->add_option("--camera", o->camera,
                  "Orbit camera AZIMUTH,ELEVATION[,DISTANCE[,FOVY]]: degrees about the up "
                  "axis and above the horizon, bounding radii from the centre, vertical field "
                  "of view in degrees")
      ->capture_default_str();
  cmd->add_option("--light-rotation", o->light,
                  "Light rotation YAW,PITCH in degrees (yaw about the up axis after pitch "
                  "about the first horizontal axis)")
      ->capture_default_str();
  cmd->add_option("--mode", o->mode,
                  "multipass, singlepass, uncompressed, unshadowed, clusters, error or "
                  "supercluster")
      ->capture_default_str();
  cmd->add_option("--up", o->up,
                  "The mesh's up axis (x, y or z; default: the one the file "
                  "records); the environment's +z is turned onto it");
  cmd->add_option("--window", o->window,
                  "Ringing window on the lighting's SH: none, hanning, "
                  "lanczos")
      ->capture_default_str();
  cmd->add_option("--tonemap", o->tonemap,
                  "Tone curve of a PNG: none (clip at 1, as the viewer) or filmic (the ACES fit "
                  "of Narkowicz 2015)")
      ->capture_default_str();
  cmd->add_option("--exposure", o->exposure, "Exposure in EV (stops): radiance x 2^EV")
      ->capture_default_str();
  cmd->add_flag("--no-background", o->no_background, "Do not draw the environment behind");
  cmd->add_option("--material", o->material, kMaterialHelp);
  cmd->add_option("--frames", o->frames,
                  "Render this many frames and report the median timings (the image is the "
                  "last)")
      ->capture_default_str();
  cmd->add_flag("--json", o->json, "Print the frame's figures as JSON on stdout");
  cmd->add_flag("-q,--quiet", o->quiet, "No summary on stderr (warnings still print)");
  cmd->callback([o] {
    check_size(o->width, o->height);
    if (o->frames < 1) throw InputError("--frames", "must be at least 1");
    if (!o->up.empty()) parse_up(o->up);
    const sh::Window window = sh::parse_window(o->window);
    gl::FrameSettings settings;
    settings.mode = gl::parse_mode(o->mode);
    settings.camera = parse_camera(o->camera);
    (void)parse_light_rotation(o->light);  // checked before the file is read
    settings.exposure_ev = o->exposure;
    settings.background = !o->no_background;
    check_output("--output", o->out, {".png", ".exr"}, {o->in, o->env});
    const bool exr = lower_extension(o->out) == ".exr";
    const render::ToneCurve curve = render::parse_tone_curve(o->tonemap);
    if (exr && curve != render::ToneCurve::None)
      throw InputError("--tonemap", "applies to PNG output; an EXR holds linear radiance");
    const CpcaFile file = read_cpca(o->in);
    const char up = resolve_up(o->up, file.header.up, o->in);
    settings.light = parse_light(o->light, up);
    settings.material = runtime_material(file, o->material);
    lighting::Environment env = load_env(o->env);
    auto context = open_hidden_context(o->width, o->height);
    gl::Scene scene(file, std::move(env), up, window);
    const std::string why = scene.unavailable(settings.mode);
    if (!why.empty()) throw InputError(o->in, std::string(to_string(settings.mode)) + ": " + why);
    render::Rgb8Image image;
    const gl::FrameStats stats =
        median_frames(scene, settings, o->width, o->height, o->frames, {}, &image);
    warn_supercluster_note(scene, o->in);
    // An error-mode PNG gets the heat map's colour bar (the EXR keeps the bare radiance).
    const bool colour_bar = settings.mode == gl::Mode::Error;
    if (exr || curve != render::ToneCurve::None) {
      // The frame's linear image (the same frame: the scene is deterministic), exposed.
      const std::vector<float> linear = scene.render_linear(settings, o->width, o->height);
      const float gain = std::exp2(o->exposure);
      if (exr) {
        Image img{o->width, o->height, linear};
        for (float& x : img.rgb) x *= gain;
        write_exr(o->out, img);
      } else {
        image.rgb = render::to_srgb8(linear, o->exposure, curve);
        if (colour_bar) render::add_colour_bar(image, scene.heat_map());
        render::write_png(o->out, image);
      }
    } else {
      if (colour_bar) render::add_colour_bar(image, scene.heat_map());
      render::write_png(o->out, image);
    }
    if (o->json) {
      nlohmann::json j = stats_json(stats);
      j["file"] = o->in;
      j["out"] = o->out;
      j["mode"] = to_string(settings.mode);
      j["environment"] = scene.environment().name;
      j["up"] = std::string(1, up);
      j["window"] = sh::to_string(window);
      j["frames"] = o->frames;
      j["clusters"] = file.model.clusters;
      j["max_pca"] = file.model.max_pca;
      j["mean_pca"] = mean_pca(file);
      if (settings.material) j["material"] = to_string(*settings.material);
      j["gl_renderer"] = context->info().renderer;
      if (settings.mode == gl::Mode::Supercluster) {
        j["superclusters"] = scene.renderer().superclusters();
        j["supercluster_note"] = scene.supercluster_note();
      }
      print_json(j);
    }
    if (!o->quiet)
      std::fprintf(stderr,
                   "render: %s %s %dx%d: frame %.2f ms (CPU constants %.2f ms, GPU draw %.2f "
                   "ms), %zu draws, overdraw %.2f -> %s\n",
                   o->in.c_str(), to_string(settings.mode), o->width, o->height, stats.frame_ms,
                   stats.cpu_constants_ms, stats.gpu_draw_ms, stats.draws, stats.overdraw,
                   o->out.c_str());
  });
}

void register_bench_render(CLI::App& bench) {
  auto* cmd = bench.add_subcommand(
      "render",
      "Renderer benchmark: frame time and its split (CPU constants, GPU draw) per "
      "mode, median of N frames (docs/render.md)");
  struct Opts {
    std::string in, env, up, camera = "30,20,3.2,40", window = "none", material;
    int width = 1280, height = 720, frames = 20, constants_runs = 200;
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("FILE", o->in,
                  "Compressed file (.cpca); docs/render.md uses the bunny "
                  "glossy bake at 256 clusters, n' = 8")
      ->required();
  cmd->add_option("--env", o->env, "Environment map (default: the built-in sky)");
  cmd->add_option("--width", o->width, "Frame width")->capture_default_str();
  cmd->add_option("--height", o->height, "Frame height")->capture_default_str();
  cmd->add_option("--frames", o->frames, "Frames per mode (median reported)")
      ->capture_default_str();
  cmd->add_option("--constants-runs", o->constants_runs,
                  "Timed runs of the CPU cluster constants alone")
      ->capture_default_str();
  cmd->add_option("--up", o->up, "The mesh's up axis (default: the one the file records)");
  cmd->add_option("--window", o->window, "Ringing window on the lighting's SH, as prt render")
      ->capture_default_str();
  cmd->add_option("--camera", o->camera, "Orbit camera, as prt render")->capture_default_str();
  cmd->add_option("--material", o->material, kMaterialHelp);
  cmd->add_flag("--json", o->json, "Print the table as JSON on stdout");
  cmd->callback([o] {
    JsonStdout out(o->json);
    check_size(o->width, o->height);
    if (o->frames < 1) throw InputError("--frames", "must be at least 1");
    if (o->constants_runs < 1) throw InputError("--constants-runs", "must be at least 1");
    if (!o->up.empty()) parse_up(o->up);
    const sh::Window window = sh::parse_window(o->window);
    const CpcaFile file = read_cpca(o->in);
    const char up = resolve_up(o->up, file.header.up, o->in);
    gl::FrameSettings settings;
    settings.material = runtime_material(file, o->material);
    lighting::Environment env = load_env(o->env);
    auto context = open_hidden_context(o->width, o->height);
    gl::Scene scene(file, std::move(env), up, window);
    settings.camera = parse_camera(o->camera);

    // The CPU constants alone: lighting rotation + compute_constants, as the frame does it.
    std::vector<double> constants_ms;
    for (int i = 0; i < o->constants_runs; ++i) {
      const Eigen::Matrix3d r = gl::light_rotation(3.0 * i, 10.0, up);
      const auto t0 = std::chrono::steady_clock::now();
      const render::ClusterConstants c = render::compute_constants(file, scene.lighting(r));
      constants_ms.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      if (c.values.empty() && file.model.clusters > 0) throw InternalError("no constants");
    }
    const std::string kind =
        std::string(to_string(file.header.kind)) +
        (settings.material ? " (material " + to_string(*settings.material) + ")" : "");
    std::printf(
        "# prt bench render: %s, %u vertices, %u triangles, %zu clusters, n' max %d "
        "mean %.2f, %s %u x %u, %dx%d, %s, up %c, window %s\n",
        o->in.c_str(), file.header.vertices, file.header.triangles, file.model.clusters,
        file.model.max_pca, mean_pca(file), kind.c_str(), file.header.rows(), file.header.cols(),
        o->width, o->height, context->info().renderer.c_str(), up, sh::to_string(window));
    std::printf("# CPU cluster constants alone: median %.3f ms over %d runs (target < 3 ms)\n",
                median(constants_ms), o->constants_runs);
    std::printf(
        "| mode | frame ms | fps | CPU constants ms | GPU draw ms | draws | triangles drawn | "
        "overdraw |\n");
    std::printf("|---|---:|---:|---:|---:|---:|---:|---:|\n");
    nlohmann::json rows = nlohmann::json::array();
    for (gl::Mode mode : gl::kAllModes) {
      settings.mode = mode;
      const std::string why = scene.unavailable(mode);
      if (!why.empty()) {
        std::printf("| %s | n/a (%s) | | | | | | |\n", to_string(mode), why.c_str());
        rows.push_back({{"mode", to_string(mode)}, {"unavailable", why}});
        continue;
      }
      gl::FrameStats warm_up;
      scene.render_image(settings, o->width, o->height, &warm_up);
      const gl::FrameStats s = median_frames(
          scene, settings, o->width, o->height, o->frames,
          [&](int i) { settings.light = gl::light_rotation(5.0 * i, 0, up); }, nullptr);
      std::printf("| %s | %.2f | %.1f | %.3f | %.2f | %zu | %zu | %.3f |\n", to_string(mode),
                  s.frame_ms, 1000.0 / s.frame_ms, s.cpu_constants_ms, s.gpu_draw_ms, s.draws,
                  s.triangles_drawn, s.overdraw);
      std::fflush(stdout);
      nlohmann::json j = stats_json(s);
      j["mode"] = to_string(mode);
      rows.push_back(j);
      if (mode == gl::Mode::Supercluster) {
        // The same draws reading the constants from the buffer texture instead of the block.
        scene.set_supercluster_constants(gl::SuperclusterConstants::BufferTexture);
        scene.render_image(settings, o->width, o->height, &warm_up);
        const gl::FrameStats t = median_frames(
            scene, settings, o->width, o->height, o->frames,
            [&](int i) { settings.light = gl::light_rotation(5.0 * i, 0, up); }, nullptr);
        scene.set_supercluster_constants(gl::SuperclusterConstants::UniformBlock);
        std::printf(
            "| supercluster (buffer texture) | %.2f | %.1f | %.3f | %.2f | %zu | %zu | "
            "%.3f |\n",
            t.frame_ms, 1000.0 / t.frame_ms, t.cpu_constants_ms, t.gpu_draw_ms, t.draws,
            t.triangles_drawn, t.overdraw);
        nlohmann::json jt = stats_json(t);
        jt["mode"] = "supercluster (buffer texture)";
        rows.push_back(jt);
      }
    }
    // Accuracy next to time: the 8-bit multi-pass image against the single pass, and each
    // radiance mode's linear image against the uncompressed transfer's (no background).
    settings.light = Eigen::Matrix3d::Identity();
    settings.background = false;
    settings.mode = gl::Mode::Multipass;
    const render::Rgb8Image multi = scene.render_image(settings, o->width, o->height);
    settings.mode = gl::Mode::Singlepass;
    const render::Rgb8Image single = scene.render_image(settings, o->width, o->height);
    const auto compare = [&](const char* name, const render::Rgb8Image& img) {
      int worst = 0;
      std::size_t differing = 0;
      for (std::size_t i = 0; i < img.rgb.size(); ++i) {
        const int d = std::abs(int{img.rgb[i]} - int{single.rgb[i]});
        worst = std::max(worst, d);
        differing += d > 0 ? 1 : 0;
      }
      std::printf(
          "# %s vs singlepass, 8-bit sRGB: max difference %d/255, %zu of %zu "
          "channel values differ\n",
          name, worst, differing, img.rgb.size());
      return worst;
    };
    const int worst = compare("multipass", multi);
    int worst_super = -1;
    if (scene.unavailable(gl::Mode::Supercluster).empty()) {
      settings.mode = gl::Mode::Supercluster;
      worst_super = compare("supercluster", scene.render_image(settings, o->width, o->height));
    }
    warn_supercluster_note(scene, o->in);
    nlohmann::json errors = nlohmann::json::object();
    if (scene.unavailable(gl::Mode::Uncompressed).empty()) {
      settings.mode = gl::Mode::Uncompressed;
      const std::vector<float> truth = scene.render_linear(settings, o->width, o->height);
      double norm = 0;
      for (float x : truth) norm += double{x} * x;
      std::printf("# image error against uncompressed (relative RMS of linear radiance):");
      for (gl::Mode m : {gl::Mode::Multipass, gl::Mode::Supercluster, gl::Mode::Singlepass,
                         gl::Mode::Unshadowed}) {
        if (!scene.unavailable(m).empty()) continue;
        settings.mode = m;
        const std::vector<float> img = scene.render_linear(settings, o->width, o->height);
        double err = 0;
        for (std::size_t i = 0; i < img.size(); ++i)
          err += (double{img[i]} - truth[i]) * (double{img[i]} - truth[i]);
        const double rel = norm > 0 ? std::sqrt(err / norm) : 0.0;
        std::printf(" %s %.3e", to_string(m), rel);
        errors[to_string(m)] = rel;
      }
      std::printf("\n");
    }
    if (o->json)
      print_json({{"file", o->in},
                  {"up", std::string(1, up)},
                  {"window", sh::to_string(window)},
                  {"constants_ms_median", median(constants_ms)},
                  {"gl_renderer", context->info().renderer},
                  {"multipass_vs_singlepass_max_8bit", worst},
                  {"supercluster_vs_singlepass_max_8bit", worst_super},
                  {"superclusters", scene.renderer().superclusters()},
                  {"supercluster_note", scene.supercluster_note()},
                  {"relative_rms_vs_uncompressed", errors},
                  {"modes", rows}});
  });
}

}  // namespace prt::cli

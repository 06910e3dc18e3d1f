// prt demo: the main job on the built-in default scene. It runs every stage that exists so far:
// load and validate the default mesh, subdivide it to a PRT-dense vertex count, build the
// per-vertex frames, list the OpenCL devices, evaluate the SH basis at every vertex normal on
// the device and check it against the CPU twin, report the SH core's accuracy, bake diffuse and
// glossy transfer, compress both with iterative CPCA into the files the renderer reads, render
// a few PNGs of them (render/gl/scene.h), and open the viewer (prt view) when a display is there.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <unistd.h>

#include "host/bake/bake.h"
#include "host/io/bake_file.h"
#include "host/core/brdf.h"
#include "host/cl/cl_runtime.h"
#include "host/cli/commands.h"
#include "host/cli/render_options.h"
#include "host/cpca/cpca.h"
#include "host/io/cpca_file.h"
#include "host/core/error.h"
#include "host/mesh/mesh.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"
#include "host/io/mesh_file.h"
#include "host/mesh/mesh_io.h"
#include "host/mesh/mesh_subdivide.h"
#include "host/mesh/mesh_validate.h"
#include "host/core/sh.h"
#include "host/core/sh_check.h"
#include "host/cl/sh_kernel.h"
#include "host/lighting/environment.h"
#include "render/gl/gl_context.h"
#include "render/gl/scene.h"
#include "render/cpu/false_colour.h"
#include "render/cpu/tonemap.h"

namespace prt::cli {
namespace {

// The default scene's ground disc: radius in units of the bunny's largest horizontal
// half-extent.
constexpr float kGroundDiscFactor = 1.8f;
// Its diffuse bake interreflects once: the ground lights the bunny's underside; a second bounce
// adds little on a ground of albedo 0.8 seen mostly by the sky. The glossy bake has none: at
// the demo's 256 rays a bounce's gather of a glossy neighbour is visibly noisy.
constexpr int kDemoBounces = 1;
// The showcase's camera azimuth about the up axis: the bunny's front three-quarters.
constexpr double kShowcaseAzimuth = 245;
// The showcase's exposure: the forest map's sky is bright enough to clip a white diffuse bunny.
constexpr float kShowcaseExposure = -0.7f;

// The map the pictures use when the source tree's data/ is there (the CC0 forest of Greg Zaal,
// data/envmaps/README.md), else the built-in sky.
lighting::Environment demo_environment() {
  const std::filesystem::path p =
      std::filesystem::path(PRT_SOURCE_DIR) / "data/envmaps/forest_256.exr";
  std::error_code ec;
  if (std::filesystem::is_regular_file(p, ec)) return lighting::load_environment(p.string());
  return lighting::builtin_environment();
}

// `b` to the right of `a` (same height; `a` empty: `b`).
render::Rgb8Image side_by_side(const render::Rgb8Image& a, const render::Rgb8Image& b) {
  if (a.width == 0) return b;
  render::Rgb8Image out;
  out.width = a.width + b.width;
  out.height = a.height;
  out.rgb.resize(3 * static_cast<std::size_t>(out.width) * static_cast<std::size_t>(out.height));
  const auto row = [](auto& im, int y) {
    return im.rgb.begin() + 3 * static_cast<std::ptrdiff_t>(y) * im.width;
  };
  for (int y = 0; y < out.height; ++y) {
    std::copy_n(row(a, y), 3 * a.width, row(out, y));
    std::copy_n(row(b, y), 3 * b.width, row(out, y) + 3 * a.width);
  }
  return out;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Tolerance of the device SH evaluation against its float CPU twin: both run the same float
// recurrence, so they differ only by fused multiply-adds and library rounding; 1e-4 absolute
// at order 10 (|y| <= sqrt((2l+1)/(4 pi)) ~ 1.2) leaves two orders of magnitude of margin
// over what tests/cl/sh_kernel_test.cpp measures.
constexpr double kDeviceTwinTolerance = 1e-4;

// The options of `prt demo`.
struct DemoOptions {
  std::string mesh, scheme = "loop", device, out_dir = "out/demo";
  std::size_t subdivide_to = 20000;
  int order = 10;
  int rays = 256;
  int bake_order = 5;
  std::size_t clusters = 256;
  int pca = 8;
  bool json = false;
  std::string view = "auto", up;
};
// One run of the demo, stage by stage (the file's first comment); the summary collects what
// each stage reports, printed as JSON with --json.
class Demo {
 public:
  explicit Demo(const DemoOptions& o) : o_(o) {}
  void run() {
    step(1, "scene");
    scene();
    step(2, "subdivision");
    subdivide();
    step(3, "device check");
    device_check();
    step(4, "SH accuracy");
    sh_accuracy();
    step(5, "bake and compression");
    bake_and_compress();
    step(6, "pictures");
    pictures();
    std::fprintf(stderr, "demo: done in %.1f s\n", seconds_since(start_));
    if (o_.json) print_json(summary_);
    if (!agree_)
      throw std::runtime_error("device '" + device_name_ +
                               "': its SH evaluation disagrees with the CPU twin");
    open_viewer();
  }

 private:
  template <class... Args>
  void log(const char* fmt, Args... args) const {
    if (o_.json) return;
    if constexpr (sizeof...(Args) == 0)
      std::fputs(fmt, stdout);  // no arguments: the text as it is
    else
      std::printf(fmt, args...);
  }
  // Progress on stderr (results go to stdout): the step, and the time so far.
  void step(int k, const char* name) const {
    std::fprintf(stderr, "demo: step %d/%d, %s (%.1f s so far)\n", k, kSteps, name,
                 seconds_since(start_));
  }
  // A bake's progress on stderr, every tenth, with the time left.
  BakeProgress bake_progress(const char* what) const {
    auto last = std::make_shared<int>(-1);
    const auto t0 = std::chrono::steady_clock::now();
    return [what, last, t0](std::size_t done, std::size_t total, int pass, int passes,
                            std::uint64_t) {
      const double frac = (pass + double(done) / double(total)) / passes;
      const int tenth = static_cast<int>(frac * 10);
      if (tenth == *last) return;
      *last = tenth;
      const std::string eta = eta_text(seconds_since(t0), frac, 1.0);
      std::fprintf(stderr, "demo: bake %s %3.0f%%%s%s\n", what, 100 * frac, eta.empty() ? "" : ", ",
                   eta.c_str());
    };
  }
  std::string out_path(const std::string& name) const {
    return (std::filesystem::path(o_.out_dir) / name).string();
  }
  void scene();
  void subdivide();
  void device_check();
  void sh_accuracy();
  void bake_and_compress();
  void pictures();
  void open_viewer() const;

  static constexpr int kSteps = 6;
  const DemoOptions& o_;
  const std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  nlohmann::json summary_;
  Mesh mesh_;
  char up_ = 'z';
  bool ground_ = false;  // the default scene: the bunny stands on a ground disc
  bool agree_ = false;
  std::string device_name_;
};

// 1. The scene: the given mesh, the bunny when fetched, else a generated one.
void Demo::scene() {
  const auto t0 = std::chrono::steady_clock::now();
  std::string source = o_.mesh.empty() ? default_mesh_path() : o_.mesh;
  if (source.empty()) {
    mesh_ = make_mesh("plane_occluder");
    source = "generated:plane_occluder";
    log("scene: generated plane under an occluder (run meshes/fetch_bunny.sh for the bunny)\n");
    summary_["validation"] = nullptr;
  } else {
    LoadedMesh loaded = load_mesh(source);
    print_report(source, loaded.report);
    mesh_ = std::move(loaded.mesh);
    summary_["validation"] = report_json(loaded.report);
    log("scene: %s (%zu vertices, %zu triangles, %zu validation warning(s))\n", source.c_str(),
        mesh_.positions.size(), mesh_.triangles.size(), loaded.report.issues.size());
  }
  summary_["mesh"] = source;
  const bool bunny = o_.mesh.empty() && source != "generated:plane_occluder";
  ground_ = bunny;
  up_ = o_.up.empty() ? (bunny ? 'y' : 'z') : o_.up[0];
  summary_["vertices_in"] = mesh_.positions.size();
  summary_["load_seconds"] = seconds_since(t0);
}

// 2. Dense enough for per-vertex transfer.
void Demo::subdivide() {
  const auto t0 = std::chrono::steady_clock::now();
  const auto scheme =
      o_.scheme == "butterfly" ? SubdivisionScheme::Butterfly : SubdivisionScheme::Loop;
  mesh_ = subdivide_to(mesh_, o_.subdivide_to, scheme);
  if (ground_) {
    // Baked with the bunny: its contact shadow and the light bounced between them. Rings for
    // about a third of the bunny's vertex count (1 + 3 R (R + 1) vertices).
    const int rings = std::max(8, static_cast<int>(std::lround(
                                       std::sqrt(static_cast<double>(mesh_.positions.size()) / 9.0))));
    mesh_ = on_ground_disc(mesh_, up_, kGroundDiscFactor, rings);
    log("ground disc: %d rings under the bunny, %zu vertices in all\n", rings,
        mesh_.positions.size());
  }
  compute_frames(mesh_);
  const double subdiv_s = seconds_since(t0);
  std::filesystem::create_directories(o_.out_dir);
  const std::string mesh_out = out_path("mesh.ply");
  save_mesh(mesh_out, mesh_);
  log("subdivided (%s) to %zu vertices, %zu triangles, frames built, in %.2f s -> %s\n",
      o_.scheme.c_str(), mesh_.positions.size(), mesh_.triangles.size(), subdiv_s,
      mesh_out.c_str());
  summary_["vertices"] = mesh_.positions.size();
  summary_["triangles"] = mesh_.triangles.size();
  summary_["subdivide_seconds"] = subdiv_s;
  summary_["mesh_output"] = mesh_out;
}

// 3. OpenCL: the devices, then SH at every vertex normal on the device against the twin.
void Demo::device_check() {
  const auto devices = cl::list_devices();
  nlohmann::json devs = nlohmann::json::array();
  for (const auto& d : devices) devs.push_back(device_json(d));
  summary_["devices"] = devs;
  log("OpenCL devices: %zu\n", devices.size());
  for (std::size_t i = 0; i < devices.size(); ++i)
    log("  %zu: %s (%s, %u compute units)\n", i, devices[i].name.c_str(), devices[i].type.c_str(),
        devices[i].compute_units);
  const auto chosen = cl::select_devices(o_.device);
  device_name_ = chosen.front().name;
  cl::Device device(chosen.front());
  auto t0 = std::chrono::steady_clock::now();
  const auto on_device = evaluate_sh_device(device, o_.order, mesh_.normals);
  const double device_s = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  const auto on_cpu = evaluate_sh_twin(o_.order, mesh_.normals);
  const double twin_s = seconds_since(t0);
  double max_diff = 0;
  for (std::size_t i = 0; i < on_cpu.size(); ++i)
    max_diff = std::max(max_diff, static_cast<double>(std::abs(on_device[i] - on_cpu[i])));
  agree_ = max_diff <= kDeviceTwinTolerance;
  log("SH order %d at %zu normals on '%s': %.3f s (incl. kernel build), CPU twin %.3f s, "
      "max |device - twin| = %.2e (%s, tolerance %.0e)\n",
      o_.order, mesh_.normals.size(), device_name_.c_str(), device_s, twin_s, max_diff,
      agree_ ? "agree" : "DISAGREE", kDeviceTwinTolerance);
  summary_["sh_kernel"] = {{"device", device_name_},
                           {"order", o_.order},
                           {"directions", mesh_.normals.size()},
                           {"device_seconds", device_s},
                           {"twin_seconds", twin_s},
                           {"max_abs_difference", max_diff},
                           {"agree", agree_}};
}

// 4. The SH core's accuracy at the orders the project relies on.
void Demo::sh_accuracy() {
  nlohmann::json ortho = nlohmann::json::array();
  for (int n : {10, 20, 31}) {
    const auto r = sh::orthonormality_error(n);
    ortho.push_back({{"order", n}, {"max_abs_error", r.max_abs_error}});
    log("SH orthonormality at %d bands: max |G - I| = %.2e\n", n, r.max_abs_error);
  }
  summary_["orthonormality"] = ortho;
}

// 5. The bake: diffuse shadowed transfer vectors, then glossy exiting-radiance matrices; and
// 6. the compression the renderer reads: iterative CPCA of the same transfer.
void Demo::bake_and_compress() {
  nlohmann::json bakes = nlohmann::json::array();
  for (const bool glossy : {false, true}) {
    BakeOptions bo;
    bo.order = o_.bake_order;
    bo.rays = o_.rays;
    bo.device = o_.device;
    bo.kind = glossy ? TransferKind::Exit : TransferKind::Diffuse;
    bo.material = parse_material(glossy ? "phong:16" : "lambert", {0.8f, 0.8f, 0.8f});
    bo.up = up_;
    bo.bounces = glossy ? 0 : kDemoBounces;
    BakeStats stats;
    const BakeFile file = bake(mesh_, bo, &stats, bake_progress(glossy ? "glossy" : "diffuse"));
    const std::string path = out_path(glossy ? "glossy.prtb" : "diffuse.prtb");
    write_bake(path, file);
    cpca::Options co;
    co.clusters = o_.clusters;
    co.pca = o_.pca;
    cpca::Stats cs;
    const cpca::Model model = compress_bake(file, co, &cs);
    const std::string cpca_path = out_path(glossy ? "glossy.cpca" : "diffuse.cpca");
    write_cpca(cpca_path, make_cpca_file(file, model, cs, co, true));
    log("baked %s transfer (%u x %u per vertex, %d rays) in %.2f s, %.2f Mrays/s -> %s\n",
        glossy ? "glossy exit" : "diffuse", file.header.rows(), file.header.cols(), bo.rays,
        stats.seconds, static_cast<double>(stats.rays) / stats.seconds * 1e-6, path.c_str());
    log("compressed it (iterative CPCA, %zu clusters, n' = %d) in %.2f s, relative squared "
        "error %.3e, %.1fx smaller -> %s\n",
        model.clusters, model.max_pca, cs.seconds, cs.relative_error,
        static_cast<double>(file.transfer.size()) / cpca::storage_floats(model), cpca_path.c_str());
    bakes.push_back({{"output", path},
                     {"kind", to_string(bo.kind)},
                     {"seconds", stats.seconds},
                     {"rays", stats.rays},
                     {"compressed",
                      {{"output", cpca_path},
                       {"clusters", model.clusters},
                       {"pca", model.max_pca},
                       {"seconds", cs.seconds},
                       {"relative_error", cs.relative_error},
                       {"iterations", cs.iterations}}}});
  }
  summary_["bakes"] = bakes;
}

// 7. Pictures of both files (render/gl/scene.h); none without a display.
void Demo::pictures() {
  const std::string glossy_cpca = out_path("glossy.cpca");
  const std::string diffuse_cpca = out_path("diffuse.cpca");
  nlohmann::json pictures = nlohmann::json::array();
  try {
    const std::unique_ptr<gl::Context> context = open_hidden_context(1280, 720);
    const lighting::Environment env = demo_environment();
    // The showcase: front three-quarters, close enough that the scene fills the frame.
    gl::Camera showcase;
    showcase.azimuth_deg = kShowcaseAzimuth;
    showcase.elevation_deg = 15;
    showcase.distance = ground_ ? 1.75 : 2.6;
    struct Shot {
      const std::string* file;
      const char* name;
      gl::Mode mode;
      double yaw;
      int width, height;
    };
    const Shot shots[] = {{&diffuse_cpca, "diffuse", gl::Mode::Multipass, 0, 640, 540},
                          {&glossy_cpca, "glossy", gl::Mode::Multipass, 0, 640, 540},
                          {&glossy_cpca, "glossy_turned", gl::Mode::Multipass, 150, 640, 540},
                          {&glossy_cpca, "glossy_clusters", gl::Mode::Clusters, 0, 960, 540},
                          {&glossy_cpca, "glossy_error", gl::Mode::Error, 0, 960, 540}};
    std::string loaded;
    CpcaFile cf;
    std::unique_ptr<gl::Scene> scene;
    render::Rgb8Image panels;  // the first three shots side by side
    for (const Shot& shot : shots) {
      if (loaded != *shot.file) {
        scene.reset();
        cf = read_cpca(*shot.file);
        scene = std::make_unique<gl::Scene>(cf, env, up_);
        loaded = *shot.file;
      }
      gl::FrameSettings fs;
      fs.mode = shot.mode;
      fs.camera = showcase;
      fs.exposure_ev = kShowcaseExposure;
      fs.light = gl::light_rotation(shot.yaw, 0, up_);
      gl::FrameStats st;
      render::Rgb8Image image = scene->render_image(fs, shot.width, shot.height, &st);
      if (shot.mode == gl::Mode::Error) render::add_colour_bar(image, scene->heat_map());
      const std::string png = out_path(std::string(shot.name) + ".png");
      render::write_png(png, image);
      log("rendered %s (%s, %dx%d, %.1f ms, CPU constants %.2f ms) -> %s\n", shot.name,
          gl::to_string(shot.mode), shot.width, shot.height, st.frame_ms, st.cpu_constants_ms,
          png.c_str());
      pictures.push_back(
          {{"output", png}, {"mode", gl::to_string(shot.mode)}, {"frame_ms", st.frame_ms}});
      if (&shot - shots < 3) panels = side_by_side(panels, image);
    }
    const std::string png = out_path("prt_demo.png");
    render::write_png(png, panels);
    log("the showcase: diffuse, glossy, glossy with the light turned 150 degrees, under %s -> "
        "%s\n",
        env.name.c_str(), png.c_str());
    pictures.push_back({{"output", png}, {"mode", "showcase"}, {"environment", env.name}});
  } catch (const std::runtime_error& e) {
    log("no pictures: %s\n", e.what());
  }
  summary_["pictures"] = pictures;
}

// The viewer on the glossy file (this process becomes `prt view`), when asked for or when a
// display and a terminal are there outside CI.
void Demo::open_viewer() const {
  const std::string glossy_cpca = out_path("glossy.cpca");
  const bool display = std::getenv("DISPLAY") != nullptr && *std::getenv("DISPLAY") != 0;
  const bool view = o_.view == "yes" || (o_.view == "auto" && display && !o_.json &&
                                         isatty(STDIN_FILENO) && std::getenv("CI") == nullptr);
  if (!view) {
    log("pictures are in %s; open the viewer with: build/host/prt view %s --up %c\n",
        o_.out_dir.c_str(), glossy_cpca.c_str(), up_);
    return;
  }
  log("opening the viewer: prt view %s --up %c\n", glossy_cpca.c_str(), up_);
  std::fflush(stdout);
  const std::string up_arg(1, up_);
  execl("/proc/self/exe", "prt", "view", glossy_cpca.c_str(), "--up", up_arg.c_str(),
        static_cast<char*>(nullptr));
  throw std::runtime_error(std::string("cannot start the viewer: ") + std::strerror(errno));
}

}  // namespace

void register_demo(CLI::App& app) {
  auto* cmd =
      app.add_subcommand("demo",
                         "The main job on the built-in default scene (the Stanford bunny if "
                         "meshes/fetch_bunny.sh has fetched it, else a generated scene)");

  auto o = std::make_shared<DemoOptions>();
  cmd->add_option("--mesh", o->mesh, "Mesh file instead of the default scene");
  cmd->add_option("--subdivide-to", o->subdivide_to, "Vertex count to subdivide up to")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--scheme", o->scheme, "Subdivision: loop or butterfly")
      ->check(CLI::IsMember({"loop", "butterfly"}))
      ->capture_default_str();
  cmd->add_option("--order", o->order, "SH order evaluated on the device")
      ->check(CLI::Range(1, 31))
      ->capture_default_str();
  cmd->add_option("--rays", o->rays, "Rays per vertex of the demo bakes")
      ->check(CLI::Range(1, 1 << 20))
      ->capture_default_str();
  cmd->add_option("--bake-order", o->bake_order, "SH order of the demo bakes")
      ->check(CLI::Range(1, 10))
      ->capture_default_str();
  cmd->add_option("--clusters", o->clusters, "CPCA clusters of the demo compressions")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--pca", o->pca, "CPCA vectors per cluster of the demo compressions")
      ->check(CLI::Range(0, cpca::kMaxPca))
      ->capture_default_str();
  cmd->add_option("--device", o->device,
                  "OpenCL device: index, P:D, cpu|gpu|accelerator, all, or a name substring "
                  "(default: first GPU, else first device)");
  cmd->add_option("--out-dir", o->out_dir, "Where the subdivided mesh is written")
      ->capture_default_str();
  cmd->add_option("--view", o->view,
                  "Open the viewer at the end: auto (when a display is there and stdin is a "
                  "terminal), yes, no")
      ->check(CLI::IsMember({"auto", "yes", "no"}))
      ->capture_default_str();
  cmd->add_option("--up", o->up,
                  "The mesh's up axis for the bakes (recorded in the files), "
                  "the pictures and the viewer (default: y for the bunny, z "
                  "otherwise)")
      ->check(CLI::IsMember({"x", "y", "z"}));
  cmd->add_flag("--json", o->json, "Print a JSON summary on stdout");
  cmd->callback([o] { Demo(*o).run(); });
}

}  // namespace prt::cli

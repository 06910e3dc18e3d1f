// prt view FILE.cpca [--env MAP]: the desktop viewer (docs/render.md). A GLFW window
// (render/gl/gl_context.h), the frame of render/gl/scene.h, and a Dear ImGui panel on top.
//
// Mouse (ignored while the panel wants it): left drag orbits the camera (azimuth, elevation),
// the wheel zooms, right drag (or shift + left drag) rotates the light (yaw about the scene's up
// axis, pitch about the horizontal axis). Keys: 1-7 select the modes in the order of
// gl::kAllModes, B toggles the background, R resets the light, Esc closes the window.
#include <epoxy/gl.h>
// epoxy provides the GL declarations; GLFW must not include its own.
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>
#include <imgui.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "host/core/brdf.h"
#include "host/cli/commands.h"
#include "host/cli/render_options.h"
#include "host/io/cpca_file.h"
#include "host/core/error.h"
#include "host/core/sh_projection.h"
#include "host/lighting/environment.h"
#include "render/cpu/false_colour.h"
#include "render/gl/gl_context.h"
#include "render/gl/scene.h"
#include "render/cpu/shading.h"
#include "render/cpu/tonemap.h"

namespace prt::cli {
namespace {

constexpr double kDegreesPerPixel = 0.3;  // drag sensitivity, camera and light
constexpr double kZoomPerStep = 0.9;      // distance factor per wheel step
constexpr double kMinDistance = 1.05, kMaxDistance = 100;
constexpr double kMaxElevation = 89;
constexpr float kMaxExposure = 8;
constexpr double kFpsSmoothing = 0.05;  // weight of the newest frame in the smoothed fps
// The panel's Phong exponent slider (incident files), logarithmic: from a broad lobe to one
// far sharper than light order 10 resolves (about exponent 70, host/core/brdf.h).
constexpr float kMinSliderExponent = 1, kMaxSliderExponent = 1000;

// Dear ImGui with the GLFW and OpenGL 3 backends for one window; shut down on destruction
// (before the window's context goes).
class ImGuiSession {
 public:
  explicit ImGuiSession(GLFWwindow* window) {
    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGui::GetIO().IniFilename = nullptr;  // no imgui.ini in the working directory
    ImGui::StyleColorsDark();
    if (!ImGui_ImplGlfw_InitForOpenGL(window, true)) {
      ImGui::DestroyContext();
      throw std::runtime_error("cannot initialise the Dear ImGui GLFW backend");
    }
    if (!ImGui_ImplOpenGL3_Init("#version 330")) {
      ImGui_ImplGlfw_Shutdown();
      ImGui::DestroyContext();
      throw std::runtime_error("cannot initialise the Dear ImGui OpenGL 3 backend");
    }
  }
  ~ImGuiSession() {
    ImGui_ImplOpenGL3_Shutdown();
    ImGui_ImplGlfw_Shutdown();
    ImGui::DestroyContext();
  }
  ImGuiSession(const ImGuiSession&) = delete;
  ImGuiSession& operator=(const ImGuiSession&) = delete;
};

// Cluster figures of the file, for the panel and --json.
struct PcaFigures {
  int max = 0;
  double mean = 0;  // mean n'_k over clusters
};

PcaFigures pca_figures(const CpcaFile& file) {
  PcaFigures f;
  f.max = file.model.max_pca;
  if (!file.model.pca_count.empty()) {
    double sum = 0;
    for (int n : file.model.pca_count) sum += n;
    f.mean = sum / static_cast<double>(file.model.pca_count.size());
  }
  return f;
}

// The viewer's state beyond the frame settings.
struct ViewState {
  gl::FrameSettings settings;
  float light_yaw = 0, light_pitch = 0;  // degrees
  double fps = 0;                        // smoothed
};

void update_light(ViewState& s, char up) {
  s.settings.light = gl::light_rotation(s.light_yaw, s.light_pitch, up);
}

float wrap_degrees(float deg) {
  deg = std::fmod(deg + 180.0f, 360.0f);
  if (deg < 0) deg += 360.0f;
  return deg - 180.0f;
}

// Mouse and keyboard, from Dear ImGui's input state after NewFrame(): a press that began over
// the panel belongs to the panel for the whole drag (io.WantCaptureMouse).
void handle_input(GLFWwindow* window, const gl::Scene& scene, ViewState& s) {
  const ImGuiIO& io = ImGui::GetIO();
  gl::Camera& cam = s.settings.camera;
  if (!io.WantCaptureMouse) {
    const double dx = io.MouseDelta.x, dy = io.MouseDelta.y;
    const bool light_drag = io.MouseDown[1] || (io.MouseDown[0] && io.KeyShift);
    if (light_drag) {
      s.light_yaw = wrap_degrees(s.light_yaw + static_cast<float>(dx * kDegreesPerPixel));
      s.light_pitch =
          std::clamp(s.light_pitch + static_cast<float>(dy * kDegreesPerPixel), -90.0f, 90.0f);
      update_light(s, scene.up());
    } else if (io.MouseDown[0]) {
      cam.azimuth_deg = std::fmod(cam.azimuth_deg - dx * kDegreesPerPixel, 360.0);
      cam.elevation_deg =
          std::clamp(cam.elevation_deg + dy * kDegreesPerPixel, -kMaxElevation, kMaxElevation);
    }
    if (io.MouseWheel != 0)
      cam.distance = std::clamp(cam.distance * std::pow(kZoomPerStep, io.MouseWheel), kMinDistance,
                                kMaxDistance);
  }
  if (!io.WantCaptureKeyboard) {
    for (std::size_t i = 0; i < std::size(gl::kAllModes); ++i) {
      const int k = static_cast<int>(i);
      if ((ImGui::IsKeyPressed(GLFW_KEY_1 + k, false) ||
           ImGui::IsKeyPressed(GLFW_KEY_KP_1 + k, false)) &&
          scene.unavailable(gl::kAllModes[i]).empty())
        s.settings.mode = gl::kAllModes[i];
    }
    if (ImGui::IsKeyPressed(GLFW_KEY_B, false)) s.settings.background = !s.settings.background;
    if (ImGui::IsKeyPressed(GLFW_KEY_R, false)) {
      s.light_yaw = s.light_pitch = 0;
      update_light(s, scene.up());
    }
  }
  if (ImGui::IsKeyPressed(GLFW_KEY_ESCAPE, false)) glfwSetWindowShouldClose(window, GLFW_TRUE);
}

ImU32 srgb_colour(const float rgb[3]) {
  return ImGui::ColorConvertFloat4ToU32(ImVec4(rgb[0], rgb[1], rgb[2], 1.0f));
}

// The error mode's palette as a horizontal bar with its decades below.
void heat_map_legend(const render::HeatMap& heat) {
  ImGui::Text("relative RMS error per vertex (log10)");
  const float width = std::max(ImGui::GetContentRegionAvail().x, 160.0f);
  const float height = ImGui::GetFrameHeight();
  const ImVec2 p0 = ImGui::GetCursorScreenPos();
  ImDrawList* draw = ImGui::GetWindowDrawList();
  constexpr int kSteps = 64;
  for (int i = 0; i < kSteps; ++i) {
    float a[3], b[3];
    render::heat_colour_srgb(static_cast<double>(i) / kSteps, a);
    render::heat_colour_srgb(static_cast<double>(i + 1) / kSteps, b);
    const float x0 = p0.x + width * static_cast<float>(i) / kSteps;
    const float x1 = p0.x + width * static_cast<float>(i + 1) / kSteps;
    const ImU32 ca = srgb_colour(a), cb = srgb_colour(b);
    draw->AddRectFilledMultiColor(ImVec2(x0, p0.y), ImVec2(x1, p0.y + height), ca, cb, cb, ca);
  }
  ImGui::Dummy(ImVec2(width, height));
  const int lo = static_cast<int>(std::lround(heat.lo)),
            hi = static_cast<int>(std::lround(heat.hi));
  const int decades = std::max(hi - lo, 1);
  const float y = ImGui::GetCursorPosY();
  const float x0 = ImGui::GetCursorPosX();
  for (int d = lo; d <= lo + decades; ++d) {
    char label[16];
    std::snprintf(label, sizeof label, "1e%d", d);
    const float label_w = ImGui::CalcTextSize(label).x;
    float x = x0 + width * static_cast<float>(d - lo) / static_cast<float>(decades) - label_w / 2;
    x = std::clamp(x, x0, x0 + width - label_w);
    ImGui::SetCursorPos(ImVec2(x, y));
    ImGui::TextUnformatted(label);
  }
  ImGui::Text("max error %.3g", heat.max_error);
}

void panel(const gl::Scene& scene, const gl::FrameStats& stats, const PcaFigures& pca,
           ViewState& s) {
  const CpcaFile& file = scene.file();
  ImGui::SetNextWindowPos(ImVec2(10, 10), ImGuiCond_FirstUseEver);
  ImGui::Begin("prt view", nullptr, ImGuiWindowFlags_AlwaysAutoResize);
  ImGui::Text("%.1f fps", s.fps);
  ImGui::Text("frame %.2f ms: CPU constants %.2f ms, GPU draw %.2f ms", stats.frame_ms,
              stats.cpu_constants_ms, stats.gpu_draw_ms);
  ImGui::Separator();
  ImGui::Text("clusters %zu, n' max %d, mean %.2f", file.model.clusters, pca.max, pca.mean);
  ImGui::Text("vertices %zu, triangles %zu", file.mesh.positions.size(),
              file.mesh.triangles.size());
  ImGui::Text("draws %zu, triangles drawn %zu, overdraw %.3f", stats.draws, stats.triangles_drawn,
              stats.overdraw);
  ImGui::Text("environment: %s, up %c, window %s", scene.environment().name.c_str(), scene.up(),
              sh::to_string(scene.window()));
  ImGui::Separator();
  for (std::size_t i = 0; i < std::size(gl::kAllModes); ++i) {
    const gl::Mode mode = gl::kAllModes[i];
    const std::string why = scene.unavailable(mode);
    const std::string label = std::to_string(i + 1) + " " + gl::to_string(mode);
    ImGui::BeginDisabled(!why.empty());
    if (ImGui::RadioButton(label.c_str(), s.settings.mode == mode)) s.settings.mode = mode;
    ImGui::EndDisabled();
    if (!why.empty() && ImGui::IsItemHovered(ImGuiHoveredFlags_AllowWhenDisabled))
      ImGui::SetTooltip("%s", why.c_str());
  }
  ImGui::Separator();
  const bool false_colour =
      s.settings.mode == gl::Mode::Clusters || s.settings.mode == gl::Mode::Error;
  ImGui::BeginDisabled(false_colour);
  ImGui::SliderFloat("exposure (EV)", &s.settings.exposure_ev, -kMaxExposure, kMaxExposure, "%.2f");
  ImGui::EndDisabled();
  ImGui::Checkbox("background (B)", &s.settings.background);
  bool light_changed = ImGui::SliderFloat("light yaw", &s.light_yaw, -180, 180, "%.1f deg");
  light_changed |= ImGui::SliderFloat("light pitch", &s.light_pitch, -90, 90, "%.1f deg");
  if (ImGui::Button("reset light (R)")) {
    s.light_yaw = s.light_pitch = 0;
    light_changed = true;
  }
  if (light_changed) update_light(s, scene.up());
  if (s.settings.material) {
    // Transferred-incident files: the BRDF is applied at run time (render/cpu/lobe.h).
    ImGui::Separator();
    Material& m = *s.settings.material;
    bool phong = m.kind == Material::Kind::Phong;
    if (ImGui::RadioButton("lambert", !phong)) m.kind = Material::Kind::Lambert;
    ImGui::SameLine();
    if (ImGui::RadioButton("phong", phong)) {
      m.kind = Material::Kind::Phong;
      if (!(m.exponent >= kMinSliderExponent)) m.exponent = 16;
    }
    phong = m.kind == Material::Kind::Phong;
    float exponent = static_cast<float>(phong ? m.exponent : 16.0);
    ImGui::BeginDisabled(!phong);
    if (ImGui::SliderFloat("Phong exponent", &exponent, kMinSliderExponent, kMaxSliderExponent,
                           "%.1f", ImGuiSliderFlags_Logarithmic) &&
        phong)
      m.exponent = std::clamp(static_cast<double>(exponent), double{kMinSliderExponent},
                              double{kMaxSliderExponent});
    ImGui::EndDisabled();
  }
  if (s.settings.mode == gl::Mode::Error) {
    ImGui::Separator();
    heat_map_legend(scene.heat_map());
  }
  ImGui::End();
}

nlohmann::json stats_json(const std::string& path, const gl::Scene& scene, const gl::FrameStats& st,
                          const ViewState& s, const PcaFigures& pca, long frames,
                          const gl::ContextInfo& info) {
  const CpcaFile& file = scene.file();
  return {{"file", path},
          {"environment", scene.environment().name},
          {"up", std::string(1, scene.up())},
          {"window", sh::to_string(scene.window())},
          {"mode", gl::to_string(s.settings.mode)},
          {"frames", frames},
          {"width", st.width},
          {"height", st.height},
          {"frame_ms", st.frame_ms},
          {"cpu_constants_ms", st.cpu_constants_ms},
          {"gpu_draw_ms", st.gpu_draw_ms},
          {"fps", s.fps},
          {"draws", st.draws},
          {"overdraw", st.overdraw},
          {"triangles_drawn", st.triangles_drawn},
          {"vertices", file.mesh.positions.size()},
          {"triangles", file.mesh.triangles.size()},
          {"clusters", file.model.clusters},
          {"max_pca", pca.max},
          {"mean_pca", pca.mean},
          {"exposure", s.settings.exposure_ev},
          {"background", s.settings.background},
          {"camera",
           {{"azimuth_deg", s.settings.camera.azimuth_deg},
            {"elevation_deg", s.settings.camera.elevation_deg},
            {"distance", s.settings.camera.distance}}},
          {"light", {{"yaw_deg", s.light_yaw}, {"pitch_deg", s.light_pitch}}},
          {"material", s.settings.material ? to_string(*s.settings.material) : ""},
          {"gl_renderer", info.renderer},
          {"gl_version", info.version}};
}

// The options of `prt view`.
struct ViewOptions {
  std::string file, env, up, mode = "multipass", screenshot, camera = "30,20,3.2,40", light = "0,0",
                             window = "none", material;
  int width = 1280, height = 720;
  float exposure = 0;
  bool no_background = false, vsync = false, json = false, quiet = false;
  long frames = 0;
};

// The viewer's window: InputError("display", ...) saying what to do when there is no display
// with OpenGL 3.3.
std::unique_ptr<gl::Context> open_view_window(const ViewOptions& o) {
  gl::ContextOptions copts;
  copts.visible = true;
  copts.width = o.width;
  copts.height = o.height;
  copts.title = "prt view: " + o.file;
  try {
    return std::make_unique<gl::Context>(copts);
  } catch (const InputError&) {
    throw;
  } catch (const std::runtime_error& e) {
    // Context's message already says what to do when GLFW finds no display.
    const std::string why = e.what();
    throw InputError("display", why.find("xvfb-run") != std::string::npos
                                    ? why
                                    : why +
                                          " (the viewer needs a display with OpenGL 3.3: "
                                          "set DISPLAY or run under xvfb-run)");
  }
}

// The back buffer before the swap (after it its content is undefined), as a PNG.
void write_back_buffer(const std::string& path, int width, int height) {
  render::Rgb8Image shot;
  shot.width = width;
  shot.height = height;
  shot.rgb.resize(3 * static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  glReadBuffer(GL_BACK);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width, height, GL_RGB, GL_UNSIGNED_BYTE, shot.rgb.data());
  render::write_png(path, render::flip_rows(shot));
}

// The frame loop: input, panel, scene and panel drawn, until the window closes or --frames
// frames; `last` holds the last frame's figures. Returns the frames drawn.
long run_frames(const ViewOptions& o, GLFWwindow* window, gl::Scene& scene, const PcaFigures& pca,
                ViewState& state, gl::FrameStats& last) {
  long frames = 0;
  double previous = glfwGetTime();
  while (!glfwWindowShouldClose(window) && (o.frames == 0 || frames < o.frames)) {
    glfwPollEvents();
    int fb_w = 0, fb_h = 0;
    glfwGetFramebufferSize(window, &fb_w, &fb_h);
    if (fb_w <= 0 || fb_h <= 0) {  // minimised: nothing to draw into
      glfwWaitEventsTimeout(0.1);
      previous = glfwGetTime();
      continue;
    }
    ImGui_ImplOpenGL3_NewFrame();
    ImGui_ImplGlfw_NewFrame();
    ImGui::NewFrame();
    handle_input(window, scene, state);
    panel(scene, last, pca, state);

    last = scene.render(state.settings, fb_w, fb_h, 0);

    ImGui::Render();
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glDisable(GL_FRAMEBUFFER_SRGB);  // the panel's colours are sRGB already
    glViewport(0, 0, fb_w, fb_h);
    ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
    if (!o.screenshot.empty() && frames + 1 == o.frames)
      write_back_buffer(o.screenshot, fb_w, fb_h);
    glfwSwapBuffers(window);
    ++frames;

    const double now = glfwGetTime();
    const double interval = now - previous;
    previous = now;
    if (interval > 0) {
      const double instant = 1.0 / interval;
      // The first frame (shader compilation, uploads) seeds the average only when alone.
      state.fps = frames <= 2 ? instant : (1 - kFpsSmoothing) * state.fps + kFpsSmoothing * instant;
    }
  }
  return frames;
}

}  // namespace

void register_view(CLI::App& app) {
  auto* cmd = app.add_subcommand("view", "Interactive viewer of a compressed transfer file");

  auto o = std::make_shared<ViewOptions>();
  cmd->add_option("FILE", o->file, "Compressed transfer file (.cpca) from prt compress")
      ->required();
  cmd->add_option("--env", o->env,
                  "Environment map (equirectangular EXR or .hdr); default: the built-in sky");
  cmd->add_option("--up", o->up, "The scene's up axis (default: the one the file records)")
      ->check(CLI::IsMember({"x", "y", "z"}));
  cmd->add_option("--window", o->window,
                  "Ringing window on the lighting's SH: none, hanning, "
                  "lanczos")
      ->capture_default_str();
  cmd->add_option("--width", o->width, "Window width")
      ->check(CLI::Range(1, 16384))
      ->capture_default_str();
  cmd->add_option("--height", o->height, "Window height")
      ->check(CLI::Range(1, 16384))
      ->capture_default_str();
  cmd->add_option("--mode", o->mode,
                  "Initial mode: multipass, singlepass, uncompressed, unshadowed, clusters, "
                  "error, supercluster (keys 1-7)")
      ->capture_default_str();
  cmd->add_option("--exposure", o->exposure, "Exposure in EV (stops)")
      ->check(CLI::Range(-kMaxExposure, kMaxExposure))
      ->capture_default_str();
  cmd->add_flag("--no-background", o->no_background, "Start without the environment background");
  cmd->add_flag("--vsync", o->vsync,
                "Synchronise to the display (default off: fps measures "
                "the renderer)");
  cmd->add_option("--frames", o->frames,
                  "Render this many frames, then exit (0: until the window closes)")
      ->check(CLI::Validator(
          [](std::string& text) {
            return !text.empty() && text[0] == '-' ? "must be 0 or more, not " + text
                                                   : std::string();
          },
          "N >= 0"))
      ->capture_default_str();
  cmd->add_option("--camera", o->camera,
                  "Initial orbit camera AZIMUTH,ELEVATION[,DISTANCE[,FOVY]], as prt render")
      ->capture_default_str();
  cmd->add_option("--light-rotation", o->light, "Initial light rotation YAW,PITCH in degrees")
      ->capture_default_str();
  cmd->add_option("--material", o->material,
                  "Transferred-incident files only (an error for other kinds): the initial "
                  "run-time BRDF, lambert or phong:EXPONENT (default: the bake's material); the "
                  "panel switches it and has a Phong exponent slider");
  cmd->add_option("--screenshot", o->screenshot,
                  "With --frames N: write the last frame, panel included, as a PNG");
  cmd->add_flag("--json", o->json, "On exit print the last frame's statistics as JSON on stdout");
  cmd->add_flag("-q,--quiet", o->quiet, "No status messages on stderr (warnings still print)");
  cmd->callback([o] {
    // Options first, then the files, then the display.
    const gl::Mode initial_mode = gl::parse_mode(o->mode, "--mode");
    const gl::Camera initial_camera = parse_camera(o->camera);
    const Eigen::Vector2d initial_light = parse_light_rotation(o->light);
    if (!o->screenshot.empty() && o->frames == 0)
      throw InputError("--screenshot", "needs --frames N (the screenshot is the last frame)");
    const sh::Window lighting_window = sh::parse_window(o->window);
    const CpcaFile file = read_cpca(o->file);
    const char up = resolve_up(o->up, file.header.up, o->file);
    std::optional<Material> material;
    if (file.header.kind == TransferKind::Incident || !o->material.empty())
      material = render::incident_material(file, o->material);
    lighting::Environment env =
        o->env.empty() ? lighting::builtin_environment() : lighting::load_environment(o->env);

    const std::unique_ptr<gl::Context> context = open_view_window(*o);
    GLFWwindow* window = context->window();
    glfwSwapInterval(o->vsync ? 1 : 0);

    gl::Scene scene(file, std::move(env), up, lighting_window);
    if (const std::string why = scene.unavailable(initial_mode); !why.empty())
      throw InputError("--mode", std::string(gl::to_string(initial_mode)) + ": " + why);
    const PcaFigures pca = pca_figures(file);
    if (!o->quiet)
      std::fprintf(stderr,
                   "view: %s: %zu vertices, %zu triangles, %zu clusters (n' max %d, mean %.2f), "
                   "environment %s, %s (OpenGL %s)\n",
                   o->file.c_str(), file.mesh.positions.size(), file.mesh.triangles.size(),
                   file.model.clusters, pca.max, pca.mean, scene.environment().name.c_str(),
                   context->info().renderer.c_str(), context->info().version.c_str());

    ViewState state;
    state.settings.mode = initial_mode;
    state.settings.camera = initial_camera;
    state.light_yaw = static_cast<float>(initial_light[0]);
    state.light_pitch = static_cast<float>(initial_light[1]);
    state.settings.exposure_ev = o->exposure;
    state.settings.background = !o->no_background;
    state.settings.material = material;
    update_light(state, scene.up());

    const ImGuiSession imgui(window);
    gl::FrameStats last;
    const long frames = run_frames(*o, window, scene, pca, state, last);
    warn_supercluster_note(scene, o->file);
    if (!o->quiet)
      std::fprintf(stderr, "view: %ld frame%s, last %s %d x %d in %.2f ms (%.1f fps)\n", frames,
                   frames == 1 ? "" : "s", gl::to_string(state.settings.mode), last.width,
                   last.height, last.frame_ms, state.fps);
    if (o->json) print_json(stats_json(o->file, scene, last, state, pca, frames, context->info()));
  });
}

}  // namespace prt::cli

#include "render/gl/scene.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

#include "host/core/error.h"
#include "host/cpca/supercluster.h"
#include "render/gl/display.h"
#include "render/gl/gl_renderer.h"

namespace prt::gl {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double radians(double degrees) { return degrees * std::numbers::pi / 180.0; }

bool false_colour(Mode mode) { return mode == Mode::Clusters || mode == Mode::Error; }

}  // namespace

const char* to_string(Mode mode) {
  switch (mode) {
    case Mode::Multipass: return "multipass";
    case Mode::Singlepass: return "singlepass";
    case Mode::Uncompressed: return "uncompressed";
    case Mode::Unshadowed: return "unshadowed";
    case Mode::Clusters: return "clusters";
    case Mode::Error: return "error";
    case Mode::Supercluster: return "supercluster";
  }
  return "unknown";
}

Mode parse_mode(const std::string& name, const std::string& option) {
  std::string names;
  for (Mode m : kAllModes) {
    if (name == to_string(m)) return m;
    names += names.empty() ? "" : ", ";
    names += to_string(m);
  }
  throw InputError(option, "unknown mode '" + name + "' (one of " + names + ")");
}

Eigen::Matrix3d light_rotation(double yaw_deg, double pitch_deg, char up) {
  const Eigen::Matrix3d u = lighting::up_rotation(up);
  const Eigen::Vector3d up_axis = u * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d horizontal = u * Eigen::Vector3d::UnitX();
  return (Eigen::AngleAxisd(radians(yaw_deg), up_axis) *
          Eigen::AngleAxisd(radians(pitch_deg), horizontal))
      .toRotationMatrix();
}

Scene::Scene(const CpcaFile& file, lighting::Environment environment, char up, sh::Window window)
    : file_(file), environment_(std::move(environment)), up_(up), window_(window) {
  (void)lighting::up_rotation(up);  // validates the axis
  renderer_ = std::make_unique<CpcaRenderer>(file_);
  env_lighting_ = lighting::environment_lighting(
      environment_, static_cast<int>(file_.header.light_order), window_);
  unshadowed_ = render::unshadowed_transfer(file_);
  cluster_rgb_ = render::cluster_colours(file_);
  heat_ = render::error_colours(file_);
  if (!file_.mesh.positions.empty()) {
    Eigen::Vector3f lo = file_.mesh.positions.front(), hi = lo;
    for (const auto& p : file_.mesh.positions) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    centre_ = 0.5 * (lo.cast<double>() + hi.cast<double>());  // no float overflow
    double r2 = 0;
    for (const auto& p : file_.mesh.positions)
      r2 = std::max(r2, (p.cast<double>() - centre_).squaredNorm());
    if (r2 > 0) radius_ = std::sqrt(r2);  // else 1: every vertex at one point
  }
  if (!environment_.map.rgb.empty()) background_ = std::make_unique<Background>(environment_.map);
  presenter_ = std::make_unique<Presenter>();
  timer_ = std::make_unique<GpuTimer>();
}

Scene::~Scene() = default;

std::string Scene::unavailable(Mode mode) const {
  if (mode == Mode::Uncompressed && !file_.header.has_reference)
    return "the file holds no uncompressed transfer (compress with --keep-uncompressed)";
  if (mode == Mode::Multipass || mode == Mode::Supercluster)
    return renderer_->multipass_unavailable();
  return "";
}

void Scene::set_supercluster_constants(SuperclusterConstants source) {
  if (source == supercluster_source_) return;
  supercluster_source_ = source;
  superclusters_ready_ = false;
  supercluster_note_.clear();
}

void Scene::prepare_superclusters() {
  if (superclusters_ready_) return;
  const CpcaHeader& h = file_.header;
  std::string why;
  if (h.superclusters > 0) {
    why = renderer_->set_superclusters(file_.supercluster_of, supercluster_source_);
    if (why.empty()) {
      superclusters_ready_ = true;
      return;
    }
    why = "its " + std::to_string(h.superclusters) + " superclusters (at most " +
          std::to_string(h.max_clusters_per_draw) + " clusters per draw) do not fit: " + why;
  } else {
    why = h.version < 3 ? "it stores no superclusters (a version " + std::to_string(h.version) +
                              " file, written before they existed)"
                        : "it stores no superclusters (compressed without "
                          "--max-clusters-per-draw)";
  }
  const std::size_t budget = std::min<std::size_t>(renderer_->max_clusters_per_draw(),
                                                   std::max<std::size_t>(1, h.clusters));
  const std::vector<std::uint32_t> of_cluster =
      cpca::group_superclusters(file_.model.assignment, file_.model.clusters,
                                file_.mesh.triangle_indices(), file_.mesh.triangles.size(), budget);
  const std::string again = renderer_->set_superclusters(of_cluster, supercluster_source_);
  if (!again.empty()) throw InternalError("Scene: a load-time grouping does not fit: " + again);
  supercluster_note_ = why + "; grouped at load into " +
                       std::to_string(renderer_->superclusters()) + " superclusters of at most " +
                       std::to_string(budget) + " clusters (this GL's uniform-block limit)";
  superclusters_ready_ = true;
}

lighting::Lighting Scene::lighting(const Eigen::Matrix3d& light) const {
  return lighting::rotate(env_lighting_, light * lighting::up_rotation(up_));
}

Eigen::Vector3d Scene::eye(const Camera& camera) const {
  const double az = radians(camera.azimuth_deg), el = radians(camera.elevation_deg);
  const Eigen::Vector3d dir(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  return centre_ + camera.distance * radius_ * (lighting::up_rotation(up_) * dir);
}

Eigen::Matrix4f Scene::view_projection(const Camera& camera, int width, int height) const {
  if (!(camera.distance > 1.0) || !(camera.fovy_deg > 0 && camera.fovy_deg < 180))
    throw std::invalid_argument("Scene: camera distance must be > 1 radius, fovy in (0, 180)");
  const Eigen::Vector3d e = eye(camera);
  const Eigen::Vector3d up = lighting::up_rotation(up_) * Eigen::Vector3d::UnitZ();
  // In the renderer's frame (world times 2^frame_exponent, exact), where float neither
  // overflows nor underflows. The bounding sphere lies between distance - 1 and distance + 1
  // radii from the eye.
  const double to_frame = std::ldexp(1.0, renderer_->frame_exponent()), r = to_frame * radius_;
  const double near = std::max(1e-3 * r, 0.5 * (camera.distance - 1.0) * r);
  const double far = (camera.distance + 1.0) * r * 1.5;
  const Eigen::Matrix4f projection =
      perspective(static_cast<float>(radians(camera.fovy_deg)),
                  static_cast<float>(width) / static_cast<float>(height), static_cast<float>(near),
                  static_cast<float>(far));
  return projection * look_at((to_frame * e).cast<float>(), (to_frame * centre_).cast<float>(),
                              up.cast<float>());
}

void Scene::draw_frame(const FrameSettings& settings, int width, int height, FrameStats* stats) {
  if (width <= 0 || height <= 0)
    throw std::invalid_argument("Scene: frame size " + std::to_string(width) + " x " +
                                std::to_string(height) + " is not positive");
  const std::string why = unavailable(settings.mode);
  if (!why.empty())
    throw InputError::value("mode", std::string(to_string(settings.mode)) + ": " + why);
  if (!target_ || target_->width() != width || target_->height() != height) {
    target_.reset();
    target_ = std::make_unique<OffscreenTarget>(width, height);
  }
  FrameStats s;
  s.width = width;
  s.height = height;
  target_->clear();
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_BLEND);
  const Eigen::Vector3d e = eye(settings.camera);
  const Eigen::Matrix4f vp = view_projection(settings.camera, width, height);
  const Mode mode = settings.mode;
  // Incident files: the run-time lobe of this frame's material (a few zonal factors).
  std::optional<render::IncidentLobe> lobe;
  if (file_.header.kind == TransferKind::Incident) {
    const Material m =
        settings.material ? *settings.material : render::incident_material(file_, "");
    lobe = render::incident_lobe(m, static_cast<int>(file_.header.light_order));
    renderer_->set_lobe(*lobe);
  } else if (settings.material) {
    (void)render::incident_material(file_, "");  // InputError naming --material and the kind
  }
  const render::IncidentLobe* lobe_ptr = lobe ? &*lobe : nullptr;
  std::vector<float> rgb;
  const auto t_cpu = Clock::now();
  if (mode == Mode::Supercluster) prepare_superclusters();
  if (mode == Mode::Multipass || mode == Mode::Singlepass || mode == Mode::Supercluster) {
    const lighting::Lighting l = lighting(settings.light);
    renderer_->upload_constants(render::compute_constants(file_, l));
  } else if (mode == Mode::Uncompressed) {
    render::vertex_radiance_uncompressed(file_, lighting(settings.light), e, &rgb, lobe_ptr);
  } else if (mode == Mode::Unshadowed) {
    render::vertex_radiance_unshadowed(file_, unshadowed_, lighting(settings.light), e, &rgb,
                                       lobe_ptr);
  }
  if (!false_colour(mode)) s.cpu_constants_ms = ms_since(t_cpu);

  glFinish();
  const auto t_draw = Clock::now();
  timer_->begin();
  switch (mode) {
    case Mode::Multipass:
      renderer_->draw_multipass(e, vp);
      s.draws = 1;
      s.triangles_drawn = 0;
      for (std::size_t k = 0; k < renderer_->clusters(); ++k) {
        const std::size_t n = renderer_->cluster_triangles(k);
        s.draws += n > 0 ? 1 : 0;
        s.triangles_drawn += n;
      }
      s.overdraw = renderer_->overdraw();
      break;
    case Mode::Supercluster:
      renderer_->draw_superclusters(e, vp);
      s.draws = 1;
      s.triangles_drawn = renderer_->supercluster_triangles_drawn();
      for (std::size_t k = 0; k < renderer_->superclusters(); ++k)
        s.draws += renderer_->supercluster_triangles(k) > 0 ? 1 : 0;
      s.overdraw = renderer_->triangles() ? static_cast<double>(s.triangles_drawn) /
                                                static_cast<double>(renderer_->triangles())
                                          : 1.0;
      break;
    case Mode::Singlepass: renderer_->draw(e, vp); break;
    case Mode::Uncompressed:
    case Mode::Unshadowed: renderer_->draw_colours(rgb, vp); break;
    case Mode::Clusters: renderer_->draw_colours(cluster_rgb_, vp); break;
    case Mode::Error: renderer_->draw_colours(heat_.rgb, vp); break;
  }
  timer_->end();
  glFinish();
  s.gpu_draw_ms = ms_since(t_draw);
  if (mode != Mode::Multipass && mode != Mode::Supercluster) {
    s.draws = 1;
    s.triangles_drawn = renderer_->triangles();
    s.overdraw = 1;
  }
  if (settings.background && background_) {
    const Eigen::Matrix3d q = settings.light * lighting::up_rotation(up_);
    background_->draw(vp, q.transpose().cast<float>(), 1.0f);
  }
  glDepthFunc(GL_LESS);
  *stats = s;
}

FrameStats Scene::render(const FrameSettings& settings, int width, int height, GLuint destination) {
  const auto t0 = Clock::now();
  FrameStats s;
  draw_frame(settings, width, height, &s);
  glBindFramebuffer(GL_FRAMEBUFFER, destination);
  glViewport(0, 0, width, height);
  presenter_->present(target_->colour_texture(),
                      false_colour(settings.mode) ? 0.0f : settings.exposure_ev);
  glFinish();
  s.gpu_query_ms = timer_->elapsed_ms();
  s.frame_ms = ms_since(t0);
  return s;
}

render::Rgb8Image Scene::render_image(const FrameSettings& settings, int width, int height,
                                      FrameStats* stats) {
  if (width <= 0 || height <= 0)
    throw std::invalid_argument("Scene: image size " + std::to_string(width) + " x " +
                                std::to_string(height) + " is not positive");
  if (!rgb8_ || rgb8_->width() != width || rgb8_->height() != height) {
    rgb8_.reset();
    rgb8_ = std::make_unique<Rgb8Target>(width, height);
  }
  const FrameStats s = render(settings, width, height, rgb8_->framebuffer());
  if (stats) *stats = s;
  return rgb8_->read();
}

std::vector<float> Scene::render_linear(const FrameSettings& settings, int width, int height,
                                        FrameStats* stats) {
  const auto t0 = Clock::now();
  FrameStats s;
  draw_frame(settings, width, height, &s);
  glFinish();
  s.gpu_query_ms = timer_->elapsed_ms();
  s.frame_ms = ms_since(t0);
  if (stats) *stats = s;
  std::vector<float> bottom_up = target_->read_rgb();
  std::vector<float> out(bottom_up.size());
  const std::size_t row = 3 * static_cast<std::size_t>(width);
  for (int y = 0; y < height; ++y)
    std::copy_n(
        bottom_up.begin() + static_cast<std::ptrdiff_t>(row * static_cast<std::size_t>(y)), row,
        out.begin() + static_cast<std::ptrdiff_t>(row * static_cast<std::size_t>(height - 1 - y)));
  return out;
}

}  // namespace prt::gl

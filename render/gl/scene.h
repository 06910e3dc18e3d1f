// One frame of the renderer, end to end (docs/render.md), shared by `prt view` and `prt render`:
// the environment's SH lighting rotated by the user, the CPU work of the chosen mode (cluster
// constants, or a CPU per-vertex evaluation), the mesh draw, the background, and the present
// pass (exposure, sRGB). Needs a current OpenGL 3.3 core context (render/gl/gl_context.h).
//
// Modes (the names of `prt render --mode` and of the viewer's switches):
//   multipass    the paper's draw loop: depth pass, then one additive pass per cluster
//                (CpcaRenderer::draw_multipass); the default
//   singlepass   every vertex fetches its cluster's constants from a buffer texture
//                (CpcaRenderer::draw)
//   uncompressed the file's uncompressed transfer evaluated per vertex on the CPU
//                (render::vertex_radiance_uncompressed; needs a file written with
//                --keep-uncompressed): the ground truth of CPCA
//   unshadowed   the same material with visibility 1 and no bounces, on the CPU
//                (render::vertex_radiance_unshadowed)
//   clusters     cluster ids in false colour (render/cpu/false_colour.h), exposure ignored
//   error        per-vertex compression error as a heat map, exposure ignored
//   supercluster the paper's section 5 loop: depth pass, then one additive pass per
//                supercluster (CpcaRenderer::draw_superclusters), with the file's grouping
//                (prt compress --max-clusters-per-draw) or, for a file without one or whose
//                grouping does not fit this GL's uniform blocks, a grouping made at load
//                (supercluster_note() says which)
//
// Camera: an orbit around the mesh's bounding-sphere centre; azimuth about the scene's up axis,
// elevation above the plane orthogonal to it, distance in bounding-sphere radii.
// Light: Q = R * up_rotation(up) (host/lighting/environment.h); R from light_rotation() or the viewer.
#pragma once

#include <epoxy/gl.h>

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "host/core/brdf.h"
#include "host/io/cpca_file.h"
#include "host/lighting/environment.h"
#include "render/cpu/false_colour.h"
#include "render/cpu/shading.h"
#include "render/cpu/tonemap.h"
#include "render/gl/gl_renderer.h"

namespace prt::gl {

class OffscreenTarget;
class Background;
class Presenter;
class GpuTimer;
class Rgb8Target;

enum class Mode { Multipass, Singlepass, Uncompressed, Unshadowed, Clusters, Error, Supercluster };
inline constexpr Mode kAllModes[] = {Mode::Multipass,   Mode::Singlepass, Mode::Uncompressed,
                                     Mode::Unshadowed,  Mode::Clusters,   Mode::Error,
                                     Mode::Supercluster};
const char* to_string(Mode mode);
// InputError(option, ...) listing the names for an unknown one.
Mode parse_mode(const std::string& name, const std::string& option = "--mode");

struct Camera {
  double azimuth_deg = 30, elevation_deg = 20;  // elevation in [-89, 89]
  double distance = 3.2;                        // bounding radii from the centre, > 1 (3.2:
                                                // the bounding sphere fits a 40-degree view)
  double fovy_deg = 40;                         // vertical field of view, (0, 180)
};

// R = rotation by yaw about the scene's up axis, after a rotation by pitch about the scene's
// first horizontal axis (up_rotation(up) * +x); degrees.
Eigen::Matrix3d light_rotation(double yaw_deg, double pitch_deg, char up);

struct FrameSettings {
  Mode mode = Mode::Multipass;
  Camera camera;
  Eigen::Matrix3d light = Eigen::Matrix3d::Identity();  // R
  float exposure_ev = 0;
  bool background = true;
  // Transferred-incident files: the run-time BRDF (render/cpu/lobe.h; lambert or phong, albedo
  // included: render::incident_material builds it). Empty: the file's own
  // (render::incident_material(file, "")). Must be empty for other kinds: InputError
  // ("--material", ...) from render().
  std::optional<Material> material;
};

struct FrameStats {
  int width = 0, height = 0;
  double cpu_constants_ms = 0;      // CPU work of the mode: lighting rotation plus cluster
                                    // constants (CPCA modes) or the per-vertex evaluation
                                    // (uncompressed, unshadowed); 0 for the false-colour modes
  double gpu_draw_ms = 0;           // the mesh draw calls, wall time from their submission to
                                    // glFinish (a glFinish before them drains earlier work): what
                                    // the GPU spends on them, also on a software rasteriser
  double gpu_query_ms = 0;          // the same calls by a GL_TIME_ELAPSED query; Mesa's llvmpipe
                                    // rasterises after the query ends, so there it reads ~0
  double frame_ms = 0;              // wall time of the whole frame, to glFinish
  std::size_t draws = 0;            // mesh draw calls (multipass: 1 + clusters with triangles;
                                    // supercluster: 1 + superclusters with triangles)
  double overdraw = 1;              // triangles drawn / triangles in the mesh (multipass and
                                    // supercluster: their ranges; depth pass not counted)
  std::size_t triangles_drawn = 0;  // colour-pass triangles
};

class Scene {
 public:
  // Keeps a reference to `file` (it must outlive the Scene). Builds the renderer, the
  // environment's lighting at the file's light order, the background, the false colours, and
  // the unshadowed transfer. InputError as CpcaRenderer (orders, n') and as
  // unshadowed_transfer; InputError::value("up", ...) for a bad axis. `window` is applied to the
  // environment's lighting once (lighting::environment_lighting): every frame's lighting is then
  // the windowed one, rotated.
  Scene(const CpcaFile& file, lighting::Environment environment, char up = 'z',
        sh::Window window = sh::Window::None);
  ~Scene();
  Scene(const Scene&) = delete;
  Scene& operator=(const Scene&) = delete;

  // Why a mode cannot be shown (empty when it can): uncompressed needs a file with the
  // uncompressed transfer; multipass and supercluster a GL whose uniform blocks hold one
  // cluster's constants (CpcaRenderer::multipass_unavailable).
  std::string unavailable(Mode mode) const;
  // How the supercluster mode's grouping was obtained, when it is not the file's own: empty
  // when the file's grouping is drawn; otherwise one sentence naming the file's state (none
  // stored, or too large for this GL) and the grouping made at load (clusters per draw). The
  // grouping is made on the first supercluster frame.
  const std::string& supercluster_note() const { return supercluster_note_; }
  // Where the supercluster mode's program reads constants (default: the uniform block, the
  // paper's design); a change takes effect on the next supercluster frame.
  void set_supercluster_constants(SuperclusterConstants source);

  // Renders into the scene's float target (re-created when the size changes), then presents it
  // into framebuffer `destination` (0: the window's) with a width x height viewport. Leaves
  // `destination` bound with that viewport, depth test and blending disabled, program 0.
  // InputError::value("mode", ...) for an unavailable mode; std::invalid_argument for a size <= 0.
  FrameStats render(const FrameSettings& settings, int width, int height, GLuint destination);

  // render() into an RGBA8 target, read back: row 0 at the top.
  render::Rgb8Image render_image(const FrameSettings& settings, int width, int height,
                                 FrameStats* stats = nullptr);
  // The frame's linear float image before the present pass (width x height x 3, row 0 at the
  // top): what tests compare against CPU evaluations.
  std::vector<float> render_linear(const FrameSettings& settings, int width, int height,
                                   FrameStats* stats = nullptr);

  // The lighting this frame uses: rotate(environment lighting, R * up_rotation(up)).
  lighting::Lighting lighting(const Eigen::Matrix3d& light) const;
  // Camera maths: the eye in world coordinates; the matrix maps the renderer's frame
  // (CpcaRenderer::frame_exponent) to clip space.
  Eigen::Vector3d eye(const Camera& camera) const;
  Eigen::Matrix4f view_projection(const Camera& camera, int width, int height) const;

  const CpcaFile& file() const { return file_; }
  const lighting::Environment& environment() const { return environment_; }
  const lighting::Lighting& environment_lighting() const { return env_lighting_; }
  Eigen::Vector3d centre() const { return centre_; }
  double radius() const { return radius_; }
  char up() const { return up_; }
  sh::Window window() const { return window_; }
  const CpcaRenderer& renderer() const { return *renderer_; }
  const render::HeatMap& heat_map() const { return heat_; }

 private:
  void draw_frame(const FrameSettings& settings, int width, int height, FrameStats* stats);
  void prepare_superclusters();  // once, before the first supercluster frame

  const CpcaFile& file_;
  lighting::Environment environment_;
  char up_ = 'z';
  sh::Window window_ = sh::Window::None;
  lighting::Lighting env_lighting_;
  Eigen::Vector3d centre_{0, 0, 0};
  double radius_ = 1;
  render::UnshadowedTransfer unshadowed_;
  std::vector<float> cluster_rgb_;
  render::HeatMap heat_;
  std::unique_ptr<CpcaRenderer> renderer_;
  std::unique_ptr<OffscreenTarget> target_;
  std::unique_ptr<Background> background_;
  std::unique_ptr<Presenter> presenter_;
  std::unique_ptr<GpuTimer> timer_;
  std::unique_ptr<Rgb8Target> rgb8_;
  bool superclusters_ready_ = false;
  SuperclusterConstants supercluster_source_ = SuperclusterConstants::UniformBlock;
  std::string supercluster_note_;
};

}  // namespace prt::gl

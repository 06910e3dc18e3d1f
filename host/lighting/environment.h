// Lighting environments for the renderer (docs/render.md): equirectangular HDR maps (EXR, .hdr)
// projected to SH with the core (host/core/sh_projection.h), the built-in analytic environment as the
// default, and the scene's up axis. Pure CPU, no GL.
//
// Frames: an environment is defined in its own frame with +z up (host/core/sh.h, the equirect
// convention of host/core/sh_projection.h: row 0 is the zenith). The scene (the mesh's coordinates)
// may have another up axis; up_rotation(axis) maps the environment's +z onto it. The lighting
// the renderer uses for a light rotation R (world frame) is
//   L_world(s) = L_env(Q^T s),  Q = R * up_rotation(up),
// i.e. lighting::rotate(project(env), Q); the background shows the same L_world.
#pragma once

#include <Eigen/Core>
#include <string>

#include "host/core/image.h"
#include "host/core/sh_projection.h"
#include "host/lighting/lighting.h"

namespace prt::lighting {

// An environment: a name for messages and panels ("built-in sky" or the file's path) and its
// equirectangular map (for the built-in one, the analytic function sampled by
// default_environment_map at kDefaultMapWidth x kDefaultMapHeight).
struct Environment {
  std::string name;
  Image map;
  bool builtin = false;
};

inline constexpr int kDefaultMapWidth = 256, kDefaultMapHeight = 128;

// Loads an EXR or .hdr map (host/io/image_io.h load_image) as an environment. Throws
// InputError(path, ...) for everything load_image refuses, and for a map that is not
// equirectangular (width != 2 height), or holds a negative pixel below -kNegativeTolerance times
// the map's largest value (lossy EXR compressors leave tiny negatives: those are clamped to 0,
// larger ones are refused), or a pixel above kMaxRadiance. Every reader of maps (render, view,
// reference, --auto, bench tradeoff, prt env info) loads them through here.
Environment load_environment(const std::string& path);
inline constexpr float kNegativeTolerance = 1e-3f;
// The largest pixel value accepted: the SH lighting sums radiance times solid angle over the
// sphere (4 pi) with basis values up to about 2.5 at order 10, and the renderer holds it in float
// (largest 3.4e38); 1e30 leaves eight orders of magnitude below that, and is 24 orders above the
// brightest measured sun.
inline constexpr float kMaxRadiance = 1e30f;

// An equirect map shrunk by `factor` in both directions: each texel of the result is the
// solid-angle-weighted mean of the factor x factor texels it covers (row y of an H-row map spans
// polar angles [pi y / H, pi (y + 1) / H], weight cos theta_0 - cos theta_1), so the map's
// integral of radiance over the sphere, and with it the SH band 0 of its projection, is kept
// up to rounding. Throws InputError::value("width", ...) unless factor >= 1 divides both the
// width and the height.
Image downsample_equirect(const Image& map, int factor);

// The built-in environment: name "built-in sky", builtin = true, map from default_environment_map.
Environment builtin_environment();

// The analytic environment sampled at the pixel centres of a width x height equirect map
// (both > 0; std::invalid_argument otherwise).
Image default_environment_map(int width, int height);

// SH lighting of order `order` (1..sh::kMaxOrder, else InputError("lighting", ...)) in the env
// frame: for the built-in environment default_environment(order) (exact), else
// sh::project_equirect of the map, channel-major; then band l is multiplied by
// sh::window_factor(window, l, order) (host/core/sh_projection.h; Window::None changes nothing), which
// trades the ringing of a sharp light for blur. The window commutes with rotations (it scales
// whole bands), so windowing before or after lighting::rotate gives the same lighting.
Lighting environment_lighting(const Environment& env, int order,
                              sh::Window window = sh::Window::None);

// The world-frame lighting of a scene with up axis `up` and no light rotation:
// rotate(environment_lighting(env, order, window), up_rotation(up)), i.e. the lighting of
// gl::Scene::lighting(identity) (render/gl/scene.h). The commands that measure PRT radiance (prt
// reference, prt bench tradeoff, prt bake --auto) use it, so that they measure what the renderer
// shows. InputError::value("up", ...) for a bad axis, as up_rotation.
Lighting scene_lighting(const Environment& env, int order, char up,
                        sh::Window window = sh::Window::None);

// The rotation that maps the environment's +z onto the scene's up axis: 'z' identity,
// 'y' the rotation by -90 degrees about +x (z -> y, y -> -z), 'x' the rotation by +90 degrees
// about +y (z -> x). InputError::value("up", ...) for any other letter.
Eigen::Matrix3d up_rotation(char axis);

// Linear RGB of the lighting's SH reconstruction at s (world frame), for tests and panels.
// s is normalised first (any non-zero finite vector; std::invalid_argument otherwise).
// InputError("lighting", ...) for an order outside 1..sh::kMaxOrder or rgb.size() != 3 N_l.
Eigen::Vector3d evaluate_lighting(const Lighting& lighting, const Eigen::Vector3d& s);

}  // namespace prt::lighting

// Option parsing shared by `prt render`, `prt bench render` and `prt view` (host/cli/
// cmd_render.cpp, cmd_view.cpp; the up axis also by prt reference): the camera, the light
// rotation and the up axis, with InputError naming the option for anything malformed or out of
// range; and the hidden GL context of the headless commands (render, bench render, bench
// tradeoff, demo).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>

#include "render/gl/gl_context.h"
#include "render/gl/scene.h"

namespace prt::cli {

// "AZIMUTH,ELEVATION[,DISTANCE[,FOVY]]" (degrees, bounding radii, degrees), the omitted fields
// at gl::Camera's defaults. InputError("--camera", ...) for a malformed list, an elevation
// outside [-89, 89], a distance <= 1 or above 10000, or a field of view outside (0, 180).
gl::Camera parse_camera(const std::string& text);

// "YAW,PITCH" in degrees, as (yaw, pitch). InputError("--light-rotation", ...) otherwise.
Eigen::Vector2d parse_light_rotation(const std::string& text);

// "x", "y" or "z". InputError("--up", ...) otherwise.
char parse_up(const std::string& text);

// The up axis a command uses for `file`, whose header records `file_up` (host/io/bake_file.h
// BakeHeader::up): the file's when `option` is empty (--up not given), else parse_up(option).
// An explicit axis that disagrees with the file's overrides it (e.g. for a file baked before the
// header recorded the axis), and a warning naming both axes and the file goes to stderr (also
// with --quiet, which hides only progress and status lines). InputError("--up", ...) as
// parse_up.
char resolve_up(const std::string& option, char file_up, const std::string& file);

// A hidden window's GL 3.3 context of width x height, or InputError("display", ...) with the
// context's own message, which says how to get a display (DISPLAY, or xvfb-run).
std::unique_ptr<gl::Context> open_hidden_context(int width, int height);

// Prints "warning: FILE: supercluster mode: NOTE" on stderr when the scene drew superclusters
// grouped at load rather than the file's own (gl::Scene::supercluster_note); nothing otherwise.
void warn_supercluster_note(const gl::Scene& scene, const std::string& file);

}  // namespace prt::cli

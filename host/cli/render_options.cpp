#include "host/cli/render_options.h"

#include <cmath>
#include <cstdio>
#include <sstream>
#include <vector>

#include "host/core/error.h"

namespace prt::cli {
namespace {

// "A,B[,C[,D]]" as numbers; InputError(option, ...) otherwise.
std::vector<double> parse_numbers(const std::string& text, const std::string& option,
                                  std::size_t min_count, std::size_t max_count,
                                  const std::string& form) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size() || !std::isfinite(v))
      throw InputError(option, "'" + text + "' is not " + form);
    out.push_back(v);
  }
  if (out.size() < min_count || out.size() > max_count)
    throw InputError(option, "'" + text + "' is not " + form);
  return out;
}

}  // namespace

char parse_up(const std::string& text) {
  if (text.size() != 1 || (text[0] != 'x' && text[0] != 'y' && text[0] != 'z'))
    throw InputError("--up", "'" + text + "' is not one of x, y, z");
  return text[0];
}

char resolve_up(const std::string& option, char file_up, const std::string& file) {
  if (option.empty()) return file_up;
  const char up = parse_up(option);
  if (up != file_up)
    std::fprintf(stderr,
                 "warning: --up %c overrides the up axis %c recorded in %s (the lighting is "
                 "not the one the file was baked and measured under)\n",
                 up, file_up, file.c_str());
  return up;
}

gl::Camera parse_camera(const std::string& text) {
  const std::string form = "AZIMUTH,ELEVATION[,DISTANCE[,FOVY]] (degrees, radii, degrees)";
  const std::vector<double> v = parse_numbers(text, "--camera", 2, 4, form);
  gl::Camera c;
  c.azimuth_deg = v[0];
  c.elevation_deg = v[1];
  if (v.size() > 2) c.distance = v[2];
  if (v.size() > 3) c.fovy_deg = v[3];
  if (c.elevation_deg < -89 || c.elevation_deg > 89)
    throw InputError("--camera", "elevation " + text + " is outside [-89, 89] degrees");
  if (!(c.distance > 1.0))
    throw InputError("--camera", "distance must be above 1 bounding radius, got '" + text + "'");
  // At this distance the mesh is about 5 pixels high in the largest image the renderer makes
  // (16384 pixels, the default 40-degree field of view): farther shows nothing, and keeps the
  // projection's depth range away from float's limits.
  constexpr double kMaxCameraDistance = 1e4;
  if (c.distance > kMaxCameraDistance)
    throw InputError("--camera", "distance must be at most 10000 bounding radii, got '" + text +
                                     "'");
  if (!(c.fovy_deg > 0 && c.fovy_deg < 180))
    throw InputError("--camera", "field of view must be in (0, 180) degrees, got '" + text + "'");
  return c;
}

Eigen::Vector2d parse_light_rotation(const std::string& text) {
  const std::vector<double> v =
      parse_numbers(text, "--light-rotation", 2, 2, "YAW,PITCH (degrees)");
  return {v[0], v[1]};
}

std::unique_ptr<gl::Context> open_hidden_context(int width, int height) {
  try {
    gl::ContextOptions co;
    co.width = width;
    co.height = height;
    co.visible = false;
    return std::make_unique<gl::Context>(co);
  } catch (const std::runtime_error& e) {
    // The context's message already says how to get a display (render/gl/gl_context.h).
    throw InputError("display", e.what());
  }
}

void warn_supercluster_note(const gl::Scene& scene, const std::string& file) {
  if (scene.supercluster_note().empty()) return;
  std::fprintf(stderr, "warning: %s: supercluster mode: %s\n", file.c_str(),
               scene.supercluster_note().c_str());
}

}  // namespace prt::cli

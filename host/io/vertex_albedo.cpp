#include "host/io/vertex_albedo.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "host/core/colour.h"
#include "host/core/error.h"
#include "host/io/image_io.h"

namespace prt {
namespace {

namespace fs = std::filesystem;

const char* const kForms = "auto, none, vertex-colours or texture:FILE";

// Bilinear sample of a linear RGB image at texture coordinates (u, v), (0, 0) the bottom-left
// corner, repeating outside [0, 1].
Eigen::Vector3d bilinear(const Image& image, const Eigen::Vector2d& uv) {
  const double x = uv.x() * image.width - 0.5, y = (1.0 - uv.y()) * image.height - 0.5;
  const double fx = std::floor(x), fy = std::floor(y);
  const double ax = x - fx, ay = y - fy;
  auto wrap = [](double i, int n) {
    const double m = std::fmod(i, static_cast<double>(n));
    return static_cast<int>(m < 0 ? m + n : m);
  };
  const int x0 = wrap(fx, image.width), x1 = wrap(fx + 1, image.width);
  const int y0 = wrap(fy, image.height), y1 = wrap(fy + 1, image.height);
  auto texel = [&](int px, int py) {
    const float* p = image.pixel(px, py);
    return Eigen::Vector3d(p[0], p[1], p[2]);
  };
  return (1 - ay) * ((1 - ax) * texel(x0, y0) + ax * texel(x1, y0)) +
         ay * ((1 - ax) * texel(x0, y1) + ax * texel(x1, y1));
}

// Sub-triangles per side for a triangle covering `texels` texels: at least one sample per 2,
// times `thin` (<= 1: the sampling budget's share, sample_texture_over_faces).
int grid_size(double texels, double thin) {
  const double m = std::ceil(thin * std::sqrt(std::max(0.0, texels) / 2.0));
  return static_cast<int>(std::clamp(m, 2.0, static_cast<double>(kMaxTextureGrid)));
}

// Texture area of the fan triangle (0, i, i + 1) of a face's corner coordinates, in uv units.
double uv_area(const std::vector<Eigen::Vector2f>& uvs, std::size_t i) {
  const Eigen::Vector2d e1 = (uvs[i] - uvs[0]).cast<double>(),
                        e2 = (uvs[i + 1] - uvs[0]).cast<double>();
  return 0.5 * std::abs(e1.x() * e2.y() - e1.y() * e2.x());
}

std::string colour_problem(const std::string& what, std::size_t vertex, const Eigen::Vector3d& c) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "vertex %zu's %s (%.6g, %.6g, %.6g)", vertex, what.c_str(), c.x(),
                c.y(), c.z());
  return buf;
}

// The file's vertex colours, normalised and decoded, per file vertex.
std::vector<Eigen::Vector3f> decoded_colours(const FileColour& fc, const std::string& path,
                                             std::string* description) {
  const std::size_t V = fc.vertex_colours.size();
  if (fc.coloured != V)
    throw InputError(path, std::to_string(fc.coloured) + " of the file's " + std::to_string(V) +
                               " vertices have a colour: the colour count must equal the vertex "
                               "count (use --albedo-from none to ignore the colours)");
  const std::string& type = fc.colour_type;
  double scale = 1;
  bool srgb = false;
  if (type == "uchar") {
    scale = 1.0 / 255.0;
    srgb = true;
  } else if (type == "ushort") {
    scale = 1.0 / 65535.0;
    srgb = true;
  } else if (type != "float" && type != "double") {
    throw InputError(path, "vertex colours of type '" + type +
                               "' are not read (uchar or ushort: sRGB; float or double: linear)");
  }
  std::vector<Eigen::Vector3f> out(V);
  for (std::size_t v = 0; v < V; ++v) {
    const Eigen::Vector3d c = fc.vertex_colours[v] * scale;
    if (!c.allFinite())
      throw InputError(path, colour_problem("colour is not finite", v, fc.vertex_colours[v]));
    if (c.minCoeff() < 0 || c.maxCoeff() > 1)
      throw InputError(
          path, colour_problem("colour is outside [0, 1]", v, fc.vertex_colours[v]) +
                    (srgb ? std::string() : ": float colours are linear reflectances in [0, 1]"));
    for (int k = 0; k < 3; ++k) out[v][k] = static_cast<float>(srgb ? srgb_to_linear(c[k]) : c[k]);
  }
  *description = "vertex colours (" + type + (srgb ? ", sRGB decoded)" : ", linear)");
  return out;
}

// Per file face, the corners' texture coordinates (OBJ corners, or PLY per-vertex ones).
std::vector<std::vector<Eigen::Vector2f>> face_uvs(const FileColour& fc, const std::string& path) {
  if (fc.faces.empty())
    throw InputError(path, "a texture needs texture coordinates, and the file has none");
  std::vector<std::vector<Eigen::Vector2f>> uvs(fc.faces.size());
  for (std::size_t f = 0; f < fc.faces.size(); ++f) {
    const std::vector<std::int64_t>& face = fc.faces[f];
    if (!fc.corner_uvs.empty()) {
      if (fc.corner_uvs[f].size() != face.size() && face.size() >= 3)
        throw InputError(path, "face " + std::to_string(f) +
                                   " has no texture coordinates (a texture needs them on every "
                                   "face)");
      uvs[f] = fc.corner_uvs[f];
    } else {
      for (std::int64_t v : face)
        uvs[f].push_back(v >= 0 && static_cast<std::size_t>(v) < fc.vertex_uvs.size()
                             ? fc.vertex_uvs[static_cast<std::size_t>(v)]
                             : Eigen::Vector2f::Constant(NAN));
    }
    for (const Eigen::Vector2f& t : uvs[f])
      if (!t.allFinite() && face.size() >= 3)
        throw InputError(path, "face " + std::to_string(f) +
                                   " has a texture coordinate that is missing or not finite");
  }
  return uvs;
}

// Per file vertex to per mesh vertex through the loader's index map.
std::vector<Eigen::Vector3f> to_mesh(const LoadedMesh& loaded,
                                     const std::vector<Eigen::Vector3f>& per_file_vertex) {
  std::vector<Eigen::Vector3f> out(loaded.mesh.positions.size(), Eigen::Vector3f::Zero());
  for (std::size_t i = 0; i < loaded.index_map.size() && i < per_file_vertex.size(); ++i)
    if (loaded.index_map[i] >= 0)
      out[static_cast<std::size_t>(loaded.index_map[i])] = per_file_vertex[i];
  return out;
}

}  // namespace

AlbedoFrom parse_albedo_from(const std::string& spec) {
  AlbedoFrom a;
  if (spec == "auto") return a;
  if (spec == "none") {
    a.source = AlbedoFrom::Source::None;
  } else if (spec == "vertex-colours") {
    a.source = AlbedoFrom::Source::VertexColours;
  } else if (spec.rfind("texture:", 0) == 0 && spec.size() > 8) {
    a.source = AlbedoFrom::Source::Texture;
    a.texture = spec.substr(8);
  } else {
    throw InputError::value("albedo_from", "'" + spec + "' is not one of " + kForms);
  }
  return a;
}

std::vector<Eigen::Vector3f> sample_texture_over_faces(
    const std::vector<Eigen::Vector3f>& positions,
    const std::vector<std::vector<std::int64_t>>& faces,
    const std::vector<std::vector<Eigen::Vector2f>>& corner_uvs, const Image& texture,
    std::size_t* wrapped) {
  PRT_CHECK(faces.size() == corner_uvs.size());
  PRT_CHECK(texture.width > 0 && texture.height > 0);
  std::vector<Eigen::Vector3d> sum(positions.size(), Eigen::Vector3d::Zero());
  std::vector<double> weight(positions.size(), 0.0);
  std::size_t outside = 0;
  const double texels_per_uv = static_cast<double>(texture.width) * texture.height;
  // The samples one sample per 2 texels asks for; beyond kMaxTextureSamples (UVs that map
  // many triangles over the same texels) every grid is thinned alike.
  double wanted = 0;
  for (std::size_t f = 0; f < faces.size(); ++f)
    for (std::size_t i = 1; i + 1 < faces[f].size() && i + 1 < corner_uvs[f].size(); ++i)
      wanted += uv_area(corner_uvs[f], i) * texels_per_uv / 2.0;
  const double thin = wanted > kMaxTextureSamples ? std::sqrt(kMaxTextureSamples / wanted) : 1.0;
  for (std::size_t f = 0; f < faces.size(); ++f) {
    const std::vector<std::int64_t>& face = faces[f];
    PRT_CHECK(corner_uvs[f].size() == face.size() || face.size() < 3);
    for (std::int64_t v : face) PRT_CHECK(v >= 0 && static_cast<std::size_t>(v) < positions.size());
    for (const Eigen::Vector2f& t : corner_uvs[f])
      outside += (t.minCoeff() < 0 || t.maxCoeff() > 1) ? 1 : 0;
    for (std::size_t i = 1; i + 1 < face.size(); ++i) {  // the fan from the first corner
      const std::size_t c[3] = {0, i, i + 1};
      std::size_t v[3];
      Eigen::Vector2d uv[3];
      for (int k = 0; k < 3; ++k) {
        v[k] = static_cast<std::size_t>(face[c[k]]);
        uv[k] = corner_uvs[f][c[k]].cast<double>();
      }
      const Eigen::Vector3d p0 = positions[v[0]].cast<double>();
      const double area =
          0.5 *
          (positions[v[1]].cast<double>() - p0).cross(positions[v[2]].cast<double>() - p0).norm();
      const int m = grid_size(uv_area(corner_uvs[f], i) * texels_per_uv, thin);
      const double w = area / (static_cast<double>(m) * m);
      auto sample = [&](double b1, double b2) {
        const double b[3] = {1 - b1 - b2, b1, b2};
        const Eigen::Vector3d colour =
            bilinear(texture, b[0] * uv[0] + b[1] * uv[1] + b[2] * uv[2]);
        for (int k = 0; k < 3; ++k) {
          sum[v[k]] += w * b[k] * colour;
          weight[v[k]] += w * b[k];
        }
      };
      // Upward sub-triangles (i, j), (i + 1, j), (i, j + 1) for i + j <= m - 1; downward ones
      // (i + 1, j), (i, j + 1), (i + 1, j + 1) for i + j <= m - 2; centroids at thirds.
      for (int a = 0; a < m; ++a)
        for (int b = 0; a + b < m; ++b) {
          sample((a + 1.0 / 3.0) / m, (b + 1.0 / 3.0) / m);
          if (a + b + 1 < m) sample((a + 2.0 / 3.0) / m, (b + 2.0 / 3.0) / m);
        }
    }
  }
  std::vector<Eigen::Vector3f> out(positions.size(), Eigen::Vector3f::Zero());
  for (std::size_t v = 0; v < positions.size(); ++v)
    if (weight[v] > 0) out[v] = (sum[v] / weight[v]).cast<float>();
  if (wrapped) *wrapped = outside;
  return out;
}

VertexAlbedo vertex_albedo(const LoadedMesh& loaded, const std::string& mesh_path,
                           const AlbedoFrom& from) {
  const FileColour& fc = loaded.colour;
  VertexAlbedo result;
  AlbedoFrom::Source source = from.source;
  std::string texture = from.texture;
  if (source == AlbedoFrom::Source::Auto) {
    if (!fc.vertex_colours.empty()) {
      source = AlbedoFrom::Source::VertexColours;
    } else if (!fc.texture.empty() && !fc.faces.empty()) {
      source = AlbedoFrom::Source::Texture;
      texture = (fs::path(mesh_path).parent_path() / fc.texture).string();
    } else {
      source = AlbedoFrom::Source::None;
    }
  }
  if (source == AlbedoFrom::Source::None) {
    result.description = "none";
    return result;
  }
  if (source == AlbedoFrom::Source::VertexColours) {
    if (fc.vertex_colours.empty())
      throw InputError(mesh_path, "--albedo-from vertex-colours: the file has no vertex colours");
    result.albedo = to_mesh(loaded, decoded_colours(fc, mesh_path, &result.description));
    return result;
  }
  const std::vector<std::vector<Eigen::Vector2f>> uvs = face_uvs(fc, mesh_path);
  ColourTexture t = load_colour_texture(texture);
  for (float& x : t.image.rgb) {
    if (x < 0 || x > 1)
      throw InputError(texture, "a texel value " + std::to_string(x) +
                                    " is outside [0, 1]: a base-colour texture holds reflectances");
    if (t.srgb) x = static_cast<float>(srgb_to_linear(x));
  }
  std::vector<Eigen::Vector3f> positions(loaded.index_map.size(), Eigen::Vector3f::Zero());
  for (std::size_t i = 0; i < loaded.index_map.size(); ++i)
    if (loaded.index_map[i] >= 0)
      positions[i] = loaded.mesh.positions[static_cast<std::size_t>(loaded.index_map[i])];
  // Faces the loader dropped (degenerate, out of range: the latter are fatal before this) add
  // no area; faces of dropped vertices are dropped faces.
  std::vector<std::vector<std::int64_t>> faces = fc.faces;
  std::vector<std::vector<Eigen::Vector2f>> face_coords = uvs;
  for (std::size_t f = 0; f < faces.size(); ++f) {
    bool kept = faces[f].size() >= 3;
    for (std::int64_t v : faces[f])
      kept = kept && v >= 0 && static_cast<std::size_t>(v) < loaded.index_map.size() &&
             loaded.index_map[static_cast<std::size_t>(v)] >= 0;
    if (!kept) {
      faces[f].clear();
      face_coords[f].clear();
    }
  }
  std::size_t wrapped = 0;
  result.albedo =
      to_mesh(loaded, sample_texture_over_faces(positions, faces, face_coords, t.image, &wrapped));
  result.description = "texture " + texture + (t.srgb ? " (sRGB decoded)" : " (linear)");
  if (wrapped > 0)
    result.notes.push_back(mesh_path + ": " + std::to_string(wrapped) +
                           " texture coordinates are outside [0, 1]; they wrap (repeat)");
  return result;
}

}  // namespace prt

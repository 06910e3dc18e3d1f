// The per-vertex albedo alpha_p of a loaded mesh (Mesh::albedo; docs/bake.md, "Per-vertex
// albedo"), from the file's vertex colours or from a base-colour texture sampled over each
// vertex's one-ring.
//
// Encodings (how each source's convention is chosen, from its storage type):
//  - vertex colours stored as 8- or 16-bit unsigned integers (PLY uchar / ushort): divided by
//    255 or 65535, then sRGB-decoded (host/core/colour.h): integer colours are display colours,
//    as scanners and MeshLab write them;
//  - vertex colours stored as floats (PLY float / double, OBJ "v x y z r g b"): linear, taken
//    as they are;
//  - textures: PNG and JPEG sRGB-decoded per texel (their convention), OpenEXR linear
//    (host/io/image_io.h load_colour_texture).
// Every value must be finite and in [0, 1] after normalisation; other integer types (char,
// short, int, uint) are refused.
//
// Texture sampling: the texture is decoded to linear first, then for every triangle (each file
// face fan-split from its first corner) a grid of m^2 equal sub-triangles, m the smallest
// number >= 2 that gives at least one sample per 2 texels of the triangle's area in the texture
// (up to kMaxTextureGrid, and within kMaxTextureSamples in all), is sampled at the
// sub-triangles' centroids with bilinear filtering;
// each sample adds its colour with weight (area / m^2) x b_i to corner i (b_i its barycentric
// coordinate), and a vertex's albedo is its weighted mean: the texture averaged over the
// vertex's one-ring under the hat function of linear interpolation, so that a texture finer than
// the mesh is averaged rather than point-sampled. Texture coordinates follow OBJ / PLY: (0, 0)
// is the image's bottom-left corner; coordinates outside [0, 1] wrap (repeat).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "host/core/image.h"
#include "host/mesh/mesh_io.h"

namespace prt {

// Where the albedo comes from (prt bake --albedo-from).
struct AlbedoFrom {
  enum class Source { Auto, None, VertexColours, Texture };
  Source source = Source::Auto;
  std::string texture;  // Texture: the image file
};

// "auto", "none", "vertex-colours" or "texture:FILE"; InputError::value("albedo_from", ...)
// listing them otherwise (and for an empty FILE).
AlbedoFrom parse_albedo_from(const std::string& spec);

// Most sub-triangles per side of one triangle's sampling grid (kMaxTextureGrid^2 samples), and
// the most samples one texture gets in all before every grid is thinned alike (never below
// 2 x 2 a triangle): a bound on the time for texture coordinates that map many triangles onto
// the same texels.
inline constexpr int kMaxTextureGrid = 512;
inline constexpr double kMaxTextureSamples = double(1 << 26);

struct VertexAlbedo {
  std::vector<Eigen::Vector3f> albedo;  // per mesh vertex (loaded.mesh), or empty for none
  // What was used, for the header and the log: "none", "vertex colours (uchar, sRGB decoded)",
  // "texture FILE (PNG, sRGB decoded)", ...
  std::string description;
  // Things the user should know that are not errors: texture coordinates that wrapped.
  std::vector<std::string> notes;
};

// The albedo of `loaded` (read from `mesh_path`) by `from`. Auto picks vertex colours when the
// file has them, else the file's own texture (an OBJ material's map_Kd, relative to the mesh's
// folder) when it has one and texture coordinates, else none.
// Throws InputError(path, problem), path the mesh or the texture file, for: vertex colours asked
// for but absent, a colour count that differs from the vertex count, colours that are not
// finite or out of [0, 1] (the first vertex named), an unsupported colour type; a texture that
// is missing, unreadable or of an unsupported format (host/io/image_io.h), texture coordinates
// missing (for the file, or for some faces or vertices) or non-finite.
VertexAlbedo vertex_albedo(const LoadedMesh& loaded, const std::string& mesh_path,
                           const AlbedoFrom& from);

// The texture sampling above for one mesh-independent case: per face corner coordinates
// `corner_uvs` of the faces `faces` (indices into positions), the texture already linear.
// Returns one colour per position (black for a position no face uses). Precondition: indices in
// range and every face's corner_uvs of its size (InternalError).
std::vector<Eigen::Vector3f> sample_texture_over_faces(
    const std::vector<Eigen::Vector3f>& positions,
    const std::vector<std::vector<std::int64_t>>& faces,
    const std::vector<std::vector<Eigen::Vector2f>>& corner_uvs, const Image& linear_texture,
    std::size_t* wrapped = nullptr);

}  // namespace prt

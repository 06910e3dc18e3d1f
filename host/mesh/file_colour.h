// The colour a mesh file carries, as the file stores it (host/mesh/mesh_io.h load_mesh fills it,
// host/io/vertex_albedo.h turns it into the per-vertex albedo). Plain data.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace prt {

// What a mesh file says about its colour, numbered as the file numbers its vertices and faces
// (LoadedMesh::index_map takes a file vertex to the mesh's). Recorded as stored, unchecked:
// host/io/vertex_albedo.h checks it and makes the per-vertex albedo. STL and OFF files give
// none; glTF gives vertex colours (host/mesh/mesh_gltf.h).
struct FileColour {
  // Vertex colours: OBJ "v x y z r g b" (floats), PLY red/green/blue properties (any type,
  // integers not normalised). One entry per file vertex, or empty; `coloured` counts the
  // vertices that had one (an OBJ may colour only some of them).
  std::vector<Eigen::Vector3d> vertex_colours;
  std::size_t coloured = 0;
  std::string colour_type;  // "float" for OBJ; PLY: the properties' type ("uchar", "float", ...)
  // Texture coordinates, either per face corner (OBJ "vt" with "f v/vt"): one vector per file
  // face, one entry per corner (empty vectors for faces without), or per vertex (PLY s, t or
  // u, v properties): one per file vertex.
  std::vector<std::vector<Eigen::Vector2f>> corner_uvs;
  std::vector<Eigen::Vector2f> vertex_uvs;
  // With texture coordinates, the file's faces (PolygonSoup::faces) they belong to.
  std::vector<std::vector<std::int64_t>> faces;
  // The file's own base-colour texture: an OBJ material's map_Kd, as its .mtl names it, or "".
  std::string texture;
};

}  // namespace prt

// glTF 2.0 meshes (.gltf with its buffers, .glb) as a polygon soup, read through tinygltf
// (host/mesh/tiny_gltf.h), for host/mesh/mesh_io.h's load_mesh: the soup then goes through the
// same validation and build_mesh as every other format.
//
// What is read: the positions and triangles of the file's one mesh, all its primitives of mode
// TRIANGLES, TRIANGLE_STRIP or TRIANGLE_FAN (as the spec unrolls them), in primitive order;
// primitives sharing one POSITION accessor share their vertices. Non-indexed primitives use
// their vertices in order. The mesh is placed by the world transform (the node's matrix or TRS
// times its ancestors') of the node that instances it when exactly one node does; with a
// negative determinant the triangles' winding is reversed so that they keep facing outward
// (the spec's rule). When no node instances it, or several do, the mesh's own coordinates are
// used (several: warning "instanced-mesh"). Scenes are not walked: any number of scenes is
// accepted. Normals, texture coordinates, skins, morph targets and images are ignored (images
// are never decoded: a baseColorTexture is not read). Colour, when a primitive has a COLOR_0
// attribute or a material whose baseColorFactor is not 1: per vertex COLOR_0 (float VEC3 or
// VEC4, or normalized unsigned byte or short; alpha ignored) times the rgb of its primitive's
// baseColorFactor, both linear as the spec says (so reported as "float": linear), 1 where absent.
// A COLOR_0 of another type is "unsupported-feature", one of another count than POSITION
// "malformed".
//
// Refused (fatal issue "unsupported-feature", the message naming the feature): Draco
// (KHR_draco_mesh_compression) or meshopt (EXT_meshopt_compression) compression, any other
// extension in extensionsRequired, points or lines primitives, several meshes, sparse
// accessors, accessors without a bufferView, positions that are not float VEC3 (e.g.
// KHR_mesh_quantization), a .glb of another version than 2. Fatal "malformed": bad JSON or
// structure (tinygltf's message), indices whose component type glTF does not allow for them
// (only unsigned byte, short and int are), accessors reaching outside their bufferView or
// buffer, a node cycle, a TRIANGLES index count that is not a multiple of 3. Fatal
// "truncated": a .glb shorter than its header's length or than one of its chunks. Fatal
// "unreadable": an external buffer that cannot be read (tinygltf's message names it).
// Out-of-range indices stay out of range in the soup (validation reports them).
#pragma once
#include "host/mesh/file_colour.h"
#include "host/mesh/mesh_validate.h"

#include <string>

namespace prt {

// The soup of the glTF file `path` whose content is `bytes` (`binary`: a .glb). External buffers
// are resolved against path's directory. File-level problems are added to *issues as above;
// the soup is empty when one is fatal. Never throws for bad input. `colour`, when given,
// receives the vertex colours above (empty without any).
PolygonSoup read_gltf_soup(const std::string& path, const std::string& bytes, bool binary,
                           ValidationReport* issues, FileColour* colour = nullptr);

}  // namespace prt

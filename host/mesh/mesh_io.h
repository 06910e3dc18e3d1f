// Mesh files: OBJ, PLY (ASCII and binary), OFF (ASCII) and STL (ASCII and binary), read and
// written through OpenMesh's IO modules; glTF 2.0 (.gltf, .glb) read through tinygltf
// (host/mesh/mesh_gltf.h: its own checks instead of the census, then the same validation).
//
// Reading has two parts, because OpenMesh's readers cannot be trusted to report bad input
// (measured with OpenMesh 9.0; each case has a test in tests/mesh/mesh_io_test.cpp):
//  1. A census: a small format-specific scan that counts the records the file declares or holds
//     and checks what OpenMesh's readers hide. OBJ, ASCII OFF, ASCII PLY and ASCII STL readers
//     parse numbers with `istream >> float`, which fails on "nan"/"inf" and silently drops the
//     vertex or garbles the rest of the file; a truncated binary STL is mistaken for ASCII and
//     reads as empty; truncated ASCII OFF/PLY files read as garbage without an error; OBJ and STL
//     readers drop faces with fewer than 3 distinct vertices without a trace.
//  2. OpenMesh's reader proper (IOManager().read) into an importer that records the raw polygon
//     soup: every vertex, and every face with its indices as the file gives them (out-of-range
//     ones included), before any halfedge structure could reject it. The census and the soup
//     must agree on the record counts ("reader-mismatch" otherwise).
// Then host/mesh/mesh_validate.h checks the soup and builds the Mesh (triangulating polygons and
// keeping non-manifold faces). OpenMesh's own messages (omerr/omlog/omout) are captured during
// reading and writing rather than printed; they appear in error messages when relevant.
//
// Thread safety: OpenMesh's IO manager and log streams are process-wide; calls into this file
// are serialised by a mutex, so they are safe but not parallel.
#pragma once
#include "host/mesh/file_colour.h"
#include "host/mesh/mesh.h"
#include "host/mesh/mesh_validate.h"

#include <memory>
#include <mutex>
#include <string>

namespace prt {

struct LoadedMesh {
  Mesh mesh;                // triangles only; frames not computed
  ValidationReport report;  // vertices/faces as in the file; warnings describe what was repaired
  // Per vertex of the file, in file order: its index in `mesh`, or -1 when the loader dropped it
  // (unreferenced, or used only by dropped degenerate faces). Vertices are never welded, except
  // in STL, whose corners OpenMesh's reader merges by position before this map is made (the
  // file's "vertices" are then the distinct positions).
  std::vector<std::int64_t> index_map;
  FileColour colour;  // the file's colours and texture coordinates, in file numbering
};

// Reads, validates and builds a mesh. The format comes from the extension (case-insensitive):
// .obj, .ply, .off, .stl, .gltf, .glb. Throws InputError(path, problem) when the report has a fatal issue
// (missing/unreadable file, unknown format, truncated or malformed file, empty mesh, NaN or
// infinite coordinates, out-of-range indices, no valid face, reader mismatch); problem is the
// report's fatal_message(). Warnings do not throw; they are in the returned report.
// For STL (which stores each triangle's corners separately) the vertex count is the number of
// distinct positions, as OpenMesh's reader merges them.
LoadedMesh load_mesh(const std::string& path);

// Whether load_mesh reads a file of this path's extension (case-insensitive), by name only.
bool readable_mesh_path(const std::string& path);

// The same checks without throwing for bad input: a fatal problem is an issue in the report
// (and no mesh is built). For `prt mesh check`-style tools that list every problem.
ValidationReport check_mesh_file(const std::string& path);

// The raw soup of a file (census + OpenMesh reader), with file-level issues (unreadable,
// unknown-format, truncated, malformed, non-finite-coordinate found by the census,
// reader-mismatch) in *file_issues. Faces OpenMesh's reader drops without a trace (fewer than 3
// distinct vertices) are appended as empty faces so that validation counts them as degenerate.
// The soup is empty when a file-level issue is fatal.
// `colour`, when given, receives the file's colours and texture coordinates (empty for a file
// without them, or when the soup is empty).
PolygonSoup read_polygon_soup(const std::string& path, ValidationReport* file_issues,
                              FileColour* colour = nullptr);

// The bytes of `mesh` in the format of `path`'s extension, through OpenMesh's writers: .obj and
// .off as text with 9 significant digits (float round-trips exactly), .ply and .stl binary.
// Vertex normals are written to OBJ, PLY and OFF when the mesh has frames. Nothing is written
// to `path` (host/io/mesh_file.h save_mesh writes it atomically). Throws InputError(path,
// problem) for an unknown extension or a writer that fails. Precondition: every triangle index
// < mesh.positions.size() (InternalError).
std::string encode_mesh(const std::string& path, const Mesh& mesh);

namespace detail {
// For the other OpenMesh users of this library (host/mesh/mesh_subdivide.cpp), not for callers.
// OpenMesh's IO manager and log streams are process-wide: hold this while using them.
std::mutex& openmesh_mutex();
// While alive, OpenMesh's omerr/omlog/omout (which go to cerr, clog and cout by default) write
// into a string instead, so that library chatter such as "PolyMeshT::add_face: complex edge"
// never reaches the user except inside our own messages. Hold openmesh_mutex() meanwhile.
class OpenMeshLogCapture {
 public:
  OpenMeshLogCapture();
  ~OpenMeshLogCapture();
  OpenMeshLogCapture(const OpenMeshLogCapture&) = delete;
  OpenMeshLogCapture& operator=(const OpenMeshLogCapture&) = delete;
  std::string text() const;  // what OpenMesh said so far, newlines turned into spaces

 private:
  struct State;
  std::unique_ptr<State> state_;
};
}  // namespace detail

}  // namespace prt

// The census of a mesh file: what it holds, counted from its bytes independently of OpenMesh's
// readers (host/mesh/mesh_io.h says why), so that a reader that drops or invents vertices or
// faces is caught. OBJ, OFF (ASCII), PLY (ASCII and binary) and STL (ASCII and binary).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

#include "host/mesh/mesh_validate.h"

namespace prt {

struct Census {
  bool available = false;          // false: no census for this variant (e.g. binary OFF)
  bool vertex_count_known = true;  // false for STL, whose vertices OpenMesh merges
  std::size_t vertices = 0, faces = 0;
  std::size_t reader_dropped_faces = 0;  // faces OpenMesh's reader drops without a trace
  std::size_t non_finite = 0;            // vertex records with a NaN/infinite coordinate
  std::string first_non_finite;          // where the first one is, for the message
  // Vertex colours as stored, one per vertex record, or empty when the file has none: PLY's
  // vertex red, green and blue properties (integers not normalised), OBJ's "v x y z r g b".
  // Not checked here (host/io/vertex_albedo.h does). coloured counts the records that have one
  // (the others hold -1: an OBJ may colour only some). colour_type is "float" for OBJ, the PLY
  // properties' type name as the header gives it ("uchar", "float", ...; "mixed" when the
  // three differ).
  std::vector<Eigen::Vector3d> colours;
  std::size_t coloured = 0;
  std::string colour_type;
};

// The census of `data`, the whole of a file of format `ext` ("obj", "off", "ply" or "stl"; any
// other gives an unavailable census). Problems go to r: fatal ones for malformed data, with
// the line or record; non-finite coordinates counted.
Census take_census(std::string_view data, const std::string& ext, ValidationReport& r);

// Text helpers shared with host/mesh/mesh_io.cpp.
std::string lower(std::string s);           // ASCII lower case
std::string_view trim(std::string_view s);  // without leading and trailing white space
std::string plural(std::size_t n, const char* one, const char* many);  // "1 vertex", "2 vertices"

}  // namespace prt

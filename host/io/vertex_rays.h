// The --vertex-rays file: one ray count per vertex, for the bake's per-vertex rays.
#pragma once
#include <cstddef>
#include <string>
#include <vector>

namespace prt {

// Reads whitespace-separated integers, one per vertex of a mesh of `vertices` vertices.
// InputError naming the file for a file that is not a readable regular file, a token that is not
// an integer in [1, 2^24], or a count other than `vertices` (reading stops at the first count
// past it, so memory stays bounded by the mesh whatever the file's size). The range and level
// limits are checked again by the bake.
std::vector<int> read_vertex_rays(const std::string& path, std::size_t vertices);

}  // namespace prt

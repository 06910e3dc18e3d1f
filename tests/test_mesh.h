// Meshes the tests build from the generated ones. Header-only.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "host/mesh/mesh.h"
#include "host/mesh/mesh_gen.h"

namespace prt::test {

// The part of make_sphere(subdivisions) whose triangles have every corner above z = min_z, with
// only the vertices it uses: an open cap, facing outward (inward with `reversed`). No frames.
inline Mesh sphere_cap(int subdivisions, float min_z, bool reversed = false) {
  const Mesh sphere = make_sphere(subdivisions);
  Mesh cap;
  std::vector<std::uint32_t> index(sphere.positions.size(), UINT32_MAX);
  for (const auto& t : sphere.triangles) {
    if (!(sphere.positions[t[0]].z() > min_z && sphere.positions[t[1]].z() > min_z &&
          sphere.positions[t[2]].z() > min_z))
      continue;
    std::array<std::uint32_t, 3> kept;
    for (int k = 0; k < 3; ++k) {
      if (index[t[k]] == UINT32_MAX) {
        index[t[k]] = static_cast<std::uint32_t>(cap.positions.size());
        cap.positions.push_back(sphere.positions[t[k]]);
      }
      kept[k] = index[t[k]];
    }
    cap.triangles.push_back(reversed ? std::array<std::uint32_t, 3>{kept[0], kept[2], kept[1]}
                                     : kept);
  }
  return cap;
}

}  // namespace prt::test

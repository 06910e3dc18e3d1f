// Whether a mesh's faces likely face inward, for open meshes too (the validation's signed-volume
// test sees only closed ones): at sample vertices, a ray along the vertex normal and one against
// it, and how many of each escape the mesh. Outward faces see the sky in front more often than
// behind (behind lies the object); inward ones the other way round. A flat open sheet sees it
// on both sides alike and is not flagged; neither is an open shell no deeper than a hemisphere,
// whose inside rays leave through its opening.
#pragma once

#include <cstddef>
#include <string>

#include "host/mesh/mesh.h"

namespace prt::pipeline {

struct OrientationCheck {
  std::size_t vertices = 0;    // sampled (index-strided, at most the count asked)
  double front_escapes = 0;    // fraction of the rays along the normal that escape
  double back_escapes = 0;     // fraction of the rays against it that escape
  bool likely_inward = false;  // back_escapes - front_escapes > kInwardMargin
};

// The escape fractions must differ by more than this for the faces to count as inward: a sheet
// or a shell thin against its size sees the sky on both sides, and a mesh of mixed orientation
// splits its vertices between the two.
inline constexpr double kInwardMargin = 0.25;
inline constexpr std::size_t kOrientationVertices = 1024;

// The mesh needs frames (InternalError otherwise); an empty mesh gives zero counts.
OrientationCheck check_orientation(const Mesh& mesh, std::size_t vertices = kOrientationVertices);

// The warning for a check that flags the mesh, naming `file`; "" otherwise.
std::string orientation_warning(const OrientationCheck& c, const std::string& file);

}  // namespace prt::pipeline

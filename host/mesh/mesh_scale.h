// Power-of-two rescaling of a mesh into the range of coordinates that float arithmetic resolves.
//
// Embree's ray-triangle test forms products of up to three coordinate differences in float, and
// accepts only ray origins below 1.844e18 in magnitude: a mesh whose coordinates are near 1e-15
// underflows those products (every shadow ray misses) and one near 1e18 overflows them or aborts
// on an assertion. The renderer's float camera matrices and the shader's view directions square
// distances, which overflow above about 1.8e19. Transfer is scale invariant, so every pass that
// traces rays works on the mesh scaled by 2^k, and the renderer draws it in that frame. Multiplying by a power of two is exact for every float that stays normal, so
// the scaled mesh is the input's times 2^k exactly (its normals and frames unchanged), except
// coordinates below 2^-125 of the largest, which become subnormal: far below the float
// resolution of the mesh (2^-24 of its largest coordinate), they carry no geometry.
#pragma once
#include <optional>

#include "host/mesh/mesh.h"

namespace prt {

// Coordinates whose largest magnitude lies in [2^-kFloatRangeExponent, 2^kFloatRangeExponent] are
// traced and drawn as they are: the triple products Embree forms stay within 2^+-60 (about
// 1e+-18) and the squared eye distances of the renderer (at most 10^4 radii) below 2^70, far
// inside float's normal range, and the mesh every real asset has is left untouched.
inline constexpr int kFloatRangeExponent = 20;

// k such that the largest |coordinate| of `mesh` times 2^k lies in [0.5, 1) when it is outside
// [2^-kFloatRangeExponent, 2^kFloatRangeExponent]; 0 when it is inside, or for a mesh with no
// vertices or all of them at the origin. Precondition: finite coordinates (InternalError
// otherwise).
int range_exponent(const Mesh& mesh);

// A copy of `mesh` with every position times 2^exponent (exact); triangles, normals, tangents and
// bitangents copied unchanged.
Mesh scale_by_power_of_two(const Mesh& mesh, int exponent);

// The mesh the ray-tracing passes see: `mesh` itself when range_exponent is 0 (no copy),
// else its rescaled copy. Holds a reference to `mesh`, which must outlive it.
class RangeScaledMesh {
 public:
  explicit RangeScaledMesh(const Mesh& mesh);
  RangeScaledMesh(const RangeScaledMesh&) = delete;
  RangeScaledMesh& operator=(const RangeScaledMesh&) = delete;

  const Mesh& mesh() const { return scaled_ ? *scaled_ : input_; }
  int exponent() const { return exponent_; }

 private:
  const Mesh& input_;
  int exponent_;
  std::optional<Mesh> scaled_;
};

}  // namespace prt

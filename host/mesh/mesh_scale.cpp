#include "host/mesh/mesh_scale.h"

#include <cmath>

#include "host/core/error.h"

namespace prt {

int range_exponent(const Mesh& mesh) {
  float largest = 0.0f;
  for (const Eigen::Vector3f& p : mesh.positions) {
    PRT_CHECK(p.allFinite());
    largest = std::max(largest, p.cwiseAbs().maxCoeff());
  }
  if (largest == 0.0f) return 0;
  int e = 0;
  std::frexp(largest, &e);  // largest = f 2^e, f in [0.5, 1)
  const float lo = std::ldexp(1.0f, -kFloatRangeExponent),
              hi = std::ldexp(1.0f, kFloatRangeExponent);
  return largest >= lo && largest <= hi ? 0 : -e;
}

Mesh scale_by_power_of_two(const Mesh& mesh, int exponent) {
  Mesh out = mesh;
  for (Eigen::Vector3f& p : out.positions)
    for (int i = 0; i < 3; ++i) p[i] = std::ldexp(p[i], exponent);
  return out;
}

RangeScaledMesh::RangeScaledMesh(const Mesh& mesh) : input_(mesh), exponent_(range_exponent(mesh)) {
  if (exponent_ != 0) scaled_.emplace(scale_by_power_of_two(mesh, exponent_));
}

}  // namespace prt

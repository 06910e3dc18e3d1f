// Bakes a generated sphere and compresses it through the installed headers and libraries, as a
// program using the package would. Exits 0 and prints "consumer ok ..." when the bake's constant
// term matches its closed form and the compression's error is small.
#include <cmath>
#include <cstdio>
#include <numbers>

#include "host/bake/bake.h"
#include "host/bake/subsurface.h"
#include "host/cpca/cpca.h"
#include "host/mesh/mesh_gen.h"

int main() {
  prt::BakeOptions o;
  o.order = 2;
  o.rays = 64;
  o.device = "pthread";
  const prt::BakeFile f = prt::bake(prt::make_sphere(2), o);
  // A convex sphere sees the whole sky: t_0 = (1/pi) int_H y_0 cos = y_0 = 1 / sqrt(4 pi).
  const double t0 = f.transfer[0];
  const double want = 1.0 / std::sqrt(4 * std::numbers::pi);
  prt::cpca::Options co;
  co.clusters = 4;
  co.pca = 2;
  prt::cpca::Stats stats;
  (void)prt::cpca::compress(f.transfer.data(), f.header.vertices, 4, co, &stats);
  if (std::abs(t0 - want) > 1e-3 || !(stats.relative_error < 0.05)) {
    std::printf("consumer: t_0 = %.6f (expected %.6f), CPCA relative error %.3g\n", t0, want,
                stats.relative_error);
    return 1;
  }
  std::printf("consumer ok %u vertices, t_0 %.6f, CPCA relative error %.3g\n", f.header.vertices,
              t0, stats.relative_error);
  return 0;
}

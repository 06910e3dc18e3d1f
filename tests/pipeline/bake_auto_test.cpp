// prt bake --auto's plan (host/pipeline/bake_auto.h): the rays per vertex, and shadows off only
// when the mesh is proven unable to shadow itself.
#include "host/pipeline/bake_auto.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <iostream>

#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"
#include "tests/test_shapes.h"
#include "tests/test_maps.h"

namespace {

using namespace prt;

const bool kPoclDevice = [] { return setenv("POCL_DEVICES", "pthread", 1) == 0; }();

BakeOptions lambert() {
  BakeOptions o;
  o.device = "pthread";
  o.material.albedo = {0.8f, 0.8f, 0.8f};
  return o;
}

// A wide ground under a small occluder: ground vertices near the occluder's rim see a mixed
// sky (slow convergence), far ones see it almost whole (an occluder under 10 degrees of
// elevation).
Mesh wide_plane() {
  Mesh m = make_plane_occluder({8.0f, 32, 1.0f, 1.0f, 4});
  compute_frames(m);
  return m;
}

TEST(BakeAuto, PerVertexRaysGoWhereTheShadowIsMixed) {
  const Mesh m = wide_plane();
  const pipeline::AutoPlan plan =
      pipeline::plan_auto_bake(m, lambert(), 0.005, lighting::builtin_environment());
  ASSERT_EQ(plan.options.vertex_rays.size(), m.positions.size())
      << "expected per-vertex counts; reason: " << plan.choices.back().reason;
  double near_sum = 0, far_sum = 0, total = 0;
  int near_n = 0, far_n = 0;
  for (std::size_t v = 0; v < m.positions.size(); ++v) {
    const int r = plan.options.vertex_rays[v];
    EXPECT_GE(r, pipeline::kAutoMinVertexRays);
    EXPECT_LE(r, pipeline::kAutoMaxRays);
    EXPECT_EQ(r & (r - 1), 0) << "a power of two";
    total += r;
    const Eigen::Vector3f& p = m.positions[v];
    if (p.z() != 0.0f) continue;  // ground only
    const float d = std::max(std::abs(p.x()), std::abs(p.y()));
    if (d >= 0.75f && d <= 1.5f) near_sum += r, ++near_n;
    if (d >= 6.0f) far_sum += r, ++far_n;
  }
  ASSERT_GT(near_n, 0);
  ASSERT_GT(far_n, 0);
  const double near_mean = near_sum / near_n, far_mean = far_sum / far_n;
  EXPECT_GT(near_mean, 1.5 * far_mean);
  // Fewer rays than the uniform count it replaces, pilot included.
  const double per_vertex_pilot =
      static_cast<double>(m.positions.size()) * pipeline::kAutoVertexPilotRays;
  EXPECT_LT(total + per_vertex_pilot, static_cast<double>(m.positions.size()) * plan.options.rays);
  std::cout << "[ measure  ] E = 0.005, wide plane under an occluder: mean rays near the rim "
            << near_mean << ", far " << far_mean << "; " << total << " rays against "
            << static_cast<double>(m.positions.size()) * plan.options.rays << " uniform ("
            << plan.options.rays << " each)\n";
  // A looser target never gives a vertex more rays.
  const pipeline::AutoPlan loose =
      pipeline::plan_auto_bake(m, lambert(), 0.01, lighting::builtin_environment());
  ASSERT_EQ(loose.options.vertex_rays.size(), m.positions.size());
  for (std::size_t v = 0; v < m.positions.size(); ++v)
    EXPECT_LE(loose.options.vertex_rays[v], plan.options.vertex_rays[v]) << v;
}

TEST(BakeAuto, UniformRaysWhenAskedOrWhenNothingVaries) {
  const Mesh m = wide_plane();
  const pipeline::AutoPlan uniform =
      pipeline::plan_auto_bake(m, lambert(), 0.02, lighting::builtin_environment(), false);
  EXPECT_TRUE(uniform.options.vertex_rays.empty());
  EXPECT_EQ(uniform.choices.back().option, "--rays");
  EXPECT_EQ(std::to_string(uniform.options.rays), uniform.choices.back().value);
  Mesh sphere = make_sphere(4);
  compute_frames(sphere);
  const pipeline::AutoPlan convex =
      pipeline::plan_auto_bake(sphere, lambert(), 0.02, lighting::builtin_environment());
  EXPECT_FALSE(convex.options.shadows);
  EXPECT_TRUE(convex.options.vertex_rays.empty());
}

// Shadows need a proof to be turned off. A 40,962-vertex sphere with one dent of 55 vertices,
// and a sphere with a small icosahedron floating above it, are nearly convex: the pilot's 512
// index-strided vertices miss the dent and the satellite (none of the pilot's rays is blocked,
// printed; the former rule, "off when no pilot ray is blocked", turned shadows off on both),
// but neither mesh is convex, so shadows stay on. The convex sphere and box are proven and get
// shadows off.
TEST(BakeAuto, ShadowsOffOnlyWhenProven) {
  for (Mesh m : {test::dented_sphere(6, 55, 0.03f), test::sphere_with_satellite(5, 2.0f, 0.02f)}) {
    compute_frames(m);
    const pipeline::AutoPlan plan =
        pipeline::plan_auto_bake(m, lambert(), 0.02, lighting::builtin_environment());
    EXPECT_TRUE(plan.options.shadows) << m.positions.size() << " vertices";
    const pipeline::AutoChoice& c = plan.choices[1];
    ASSERT_EQ(c.option, "--shadows");
    EXPECT_NE(c.reason.find("not proven"), std::string::npos) << c.reason;
    std::cout << "[ measure  ] " << m.positions.size() << " vertices: --shadows " << c.value << ": "
              << c.reason << "\n";
  }
  for (Mesh m : {make_sphere(5), make_box(Eigen::Vector3f(1.0f, 0.5f, 2.0f), 8)}) {
    compute_frames(m);
    const pipeline::AutoPlan plan =
        pipeline::plan_auto_bake(m, lambert(), 0.02, lighting::builtin_environment());
    EXPECT_FALSE(plan.options.shadows) << m.positions.size() << " vertices";
    EXPECT_EQ(plan.options.bounces, 0);
    EXPECT_EQ(plan.choices[1].reason.rfind("proven: ", 0), 0u) << plan.choices[1].reason;
  }
}

}  // namespace

namespace {

using namespace prt;

// A dim sky with a small bright sun at 40 degrees from the zenith: an environment whose energy
// reaches high bands, unlike the built-in sky.
lighting::Environment sun_environment(float sun) {
  lighting::Environment env;
  env.name = "test sun";
  env.map = prt::test::sun_map(128, 64, 20, 13, 0.3f, sun, 2);
  return env;
}

TEST(BakeAuto, OrdersAreMeasuredUnderTheMapAndAMissIsPredicted) {
  const Mesh m = wide_plane();
  const pipeline::AutoPlan sky =
      pipeline::plan_auto_bake(m, lambert(), 0.05, lighting::builtin_environment(), false);
  const pipeline::AutoPlan sun =
      pipeline::plan_auto_bake(m, lambert(), 0.05, sun_environment(2000.0f), false);
  // The sun's energy in high bands needs a higher light order than the band-limited sky.
  EXPECT_GT(sun.options.order, sky.options.order);
  EXPECT_TRUE(sky.warnings.empty());
  EXPECT_LE(sky.expected_error, 0.05);
  // Under the sun either every part is within its share and the prediction within the target,
  // or a warning says which part is not.
  if (sun.truncation_error <= 0.025 && sun.sampling_error <= 0.025)
    EXPECT_LE(sun.expected_error, 0.05);
  else
    EXPECT_FALSE(sun.warnings.empty()) << sun.choices[2].reason;
  // A target out of reach within the caps (orders, 65536 rays) under the sun: a warning with
  // the figures, the most the caps allow, and a prediction above the target.
  const pipeline::AutoPlan tight =
      pipeline::plan_auto_bake(m, lambert(), 1e-3, sun_environment(2000.0f), false);
  ASSERT_FALSE(tight.warnings.empty());
  EXPECT_NE(tight.warnings.front().find("truncation"), std::string::npos) << tight.warnings.front();
  EXPECT_GT(tight.truncation_error, 5e-4);
  EXPECT_GT(tight.expected_error, 1e-3);
  EXPECT_GE(tight.options.order, sun.options.order);
}

}  // namespace

// The bake's seam for shared work (host/bake/bake_share.h): LocalShare's hand-out, and a bake
// driven by a share of the test's own, which hands the batches out in another order and
// records the exchanges the bake asks for.
#include "host/bake/bake_share.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "host/bake/bake.h"
#include "host/core/brdf.h"
#include "host/core/error.h"
#include "host/mesh/mesh_gen.h"

namespace {

using namespace prt;

const bool kPoclDevicesSet = [] { return setenv("POCL_DEVICES", "pthread", 1) == 0; }();

// Every vertex of [first, last) handed out exactly once over the threads, in batches of
// `batch` (the last shorter).
TEST(LocalShare, HandsOutEveryVertexOnceOverThreads) {
  LocalShare share;
  constexpr std::size_t kFirst = 7, kLast = 1000, kBatch = 64;
  for (int round = 0; round < 2; ++round) {  // start() restarts the hand-out
    share.start(kFirst, kLast, kBatch);
    std::vector<int> seen(kLast, 0);
    std::mutex m;
    auto take = [&] {
      std::size_t b, e;
      while (share.next(&b, &e)) {
        std::lock_guard<std::mutex> lock(m);
        EXPECT_TRUE(e - b == kBatch || e == kLast) << b << " " << e;
        for (std::size_t v = b; v < e; ++v) ++seen[v];
      }
    };
    std::thread t(take);
    take();
    t.join();
    for (std::size_t v = 0; v < kLast; ++v) EXPECT_EQ(seen[v], v < kFirst ? 0 : 1) << v;
  }
}

// Hands out the batches of each range last first, and records every exchange.
class ReverseShare final : public BakeShare {
 public:
  struct Exchange {
    std::size_t width;
    bool to_all;
  };
  void start(std::size_t first, std::size_t last, std::size_t batch) override {
    batches_.clear();
    for (std::size_t b = first; b < last; b += batch)
      batches_.emplace_back(b, std::min(last, b + batch));
  }
  bool next(std::size_t* begin, std::size_t* end) override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (batches_.empty()) return false;
    std::tie(*begin, *end) = batches_.back();
    batches_.pop_back();
    return true;
  }
  void exchange(float*, std::size_t width, bool to_all) override {
    exchanges.push_back({width, to_all});
  }
  std::vector<Exchange> exchanges;

 private:
  std::mutex mutex_;
  std::vector<std::pair<std::size_t, std::size_t>> batches_;
};

// The order batches are baked in changes no byte, and each pass ends with one exchange: to
// every process while a later pass reads it, to the root alone after the last pass.
TEST(BakeShare, BakeThroughAShareEqualsTheLocalBakeAndExchangesEachPass) {
  const Mesh scene = make_plane_occluder();
  struct Case {
    TransferKind kind;
    int bounces;
  };
  for (const Case c : {Case{TransferKind::Diffuse, 0}, Case{TransferKind::Diffuse, 2},
                       Case{TransferKind::Exit, 1}}) {
    BakeOptions o;
    o.order = 3;
    o.rays = 32;
    o.device = "pthread";
    o.kind = c.kind;
    o.bounces = c.bounces;
    o.batch_vertices = 16;
    if (c.kind == TransferKind::Exit) o.material = parse_material("phong:8", {0.7f, 0.7f, 0.7f});
    const BakeFile local = bake(scene, o);
    ReverseShare share;
    const BakeFile shared = bake(scene, o, nullptr, {}, &share);
    EXPECT_EQ(shared.transfer, local.transfer) << to_string(c.kind) << " " << c.bounces;
    ASSERT_EQ(share.exchanges.size(), static_cast<std::size_t>(1 + c.bounces));
    const std::size_t width = local.header.rows() * local.header.cols();
    for (int pass = 0; pass <= c.bounces; ++pass) {
      EXPECT_EQ(share.exchanges[pass].width, width) << pass;
      EXPECT_EQ(share.exchanges[pass].to_all, pass < c.bounces) << pass;
    }
  }
}

// A subsurface material is not shared between processes.
TEST(BakeShare, SubsurfaceWithSeveralProcessesIsRefused) {
  class TwoProcesses final : public BakeShare {
    void start(std::size_t, std::size_t, std::size_t) override {}
    bool next(std::size_t*, std::size_t*) override { return false; }
    void exchange(float*, std::size_t, bool) override {}
    int processes() const override { return 2; }
  } share;
  BakeOptions o;
  o.device = "pthread";
  o.material = parse_material("subsurface:skin", Eigen::Vector3f::Ones(), 1.0);
  try {
    bake(make_sphere(2), o, nullptr, {}, &share);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.subject(), "material");
  }
}

}  // namespace

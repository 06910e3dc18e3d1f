// prt bench bake [MESH]: the bake benchmark of docs/bake.md. Each configuration runs in a
// child process (so its peak memory is its own), bakes, then times a bare Embree loop casting
// the same rays on the same threads, and reports both.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "host/bake/bake.h"
#include "host/core/brdf.h"
#include "host/cli/commands.h"
#include "host/core/error.h"
#include "host/io/system_resources.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_io.h"
#include "host/rays/ray_caster.h"

namespace prt::cli {
namespace {

struct Config {
  std::string name;
  BakeOptions options;
};

// Runs one configuration in this (child) process; returns the JSON result.
nlohmann::json run_config(const Mesh& mesh, const Config& c) {
  const std::uint64_t baseline = current_rss_bytes();  // the process and the loaded mesh
  BakeStats stats;
  const BakeFile f = bake(mesh, c.options, &stats);
  const std::uint64_t peak = peak_rss_bytes();
  std::uint64_t bare_rays = 0;
  const double bare = bare_ray_loop(mesh, c.options, &bare_rays);
  const double output = static_cast<double>(f.transfer.size()) * sizeof(float);
  return {{"name", c.name},
          {"vertices", stats.vertices},
          {"rays", stats.rays},
          {"seconds", stats.seconds},
          {"rays_per_second", static_cast<double>(stats.rays) / stats.seconds},
          {"ray_seconds", stats.ray_seconds},
          {"integrate_seconds", stats.integrate_seconds},
          {"setup_seconds", stats.setup_seconds},
          {"bare_seconds", bare},
          {"bare_rays", bare_rays},
          {"peak_memory_bytes", peak},
          {"baseline_memory_bytes", baseline},
          {"output_bytes", output}};
}

}  // namespace

void register_bench(CLI::App& app) {
  auto* bench = app.add_subcommand("bench", "Benchmarks that print tables");
  register_bench_compress(*bench);
  register_bench_coherence(*bench);
  register_bench_render(*bench);
  register_bench_tradeoff(*bench);
  register_bench_subsurface(*bench);
  register_bench_cpca_search(*bench);
  bench->require_subcommand(1);
  auto* cmd = bench->add_subcommand(
      "bake", "Bake time, rays/s and peak memory against a bare Embree loop on the same rays");
  struct Opts {
    std::string mesh;
    int rays = 1024;
    std::string device;
    std::vector<std::string> only;
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("MESH", o->mesh, "Mesh (default: the built-in default scene)");
  cmd->add_option("--rays", o->rays, "Rays per vertex")->capture_default_str();
  cmd->add_option("--device", o->device, "OpenCL device(s), as for prt bake");
  cmd->add_option("--only", o->only,
                  "Run only these configurations: diffuse5, diffuse10, glossy25, bounce2, "
                  "glossy25b1 (glossy 25 x 25 Phong with 1 bounce)");
  cmd->add_flag("--json", o->json,
                "Print one JSON document on stdout (the table goes to stderr)");
  cmd->callback([o] {
    std::string path = o->mesh.empty() ? default_mesh_path() : o->mesh;
    if (path.empty()) throw InputError("MESH", "no mesh given and no default bunny fetched");
    Mesh mesh = load_mesh(path).mesh;
    compute_frames(mesh);

    std::vector<Config> configs;
    auto base = [&] {
      BakeOptions b;
      b.rays = o->rays;
      b.device = o->device;
      b.material.albedo = {0.8f, 0.8f, 0.8f};
      return b;
    };
    {
      Config c{"diffuse5", base()};
      c.options.order = 5;
      configs.push_back(c);
      c = {"diffuse10", base()};
      c.options.order = 10;
      configs.push_back(c);
      c = {"glossy25", base()};
      c.options.order = 5;
      c.options.kind = TransferKind::Exit;
      c.options.material = parse_material("phong:16", {0.8f, 0.8f, 0.8f});
      configs.push_back(c);
      c = {"bounce2", base()};
      c.options.order = 5;
      c.options.bounces = 2;
      configs.push_back(c);
      c = {"glossy25b1", base()};
      c.options.order = 5;
      c.options.kind = TransferKind::Exit;
      c.options.material = parse_material("phong:16", {0.8f, 0.8f, 0.8f});
      c.options.bounces = 1;
      configs.push_back(c);
    }
    JsonStdout out(o->json);
    nlohmann::json results = nlohmann::json::array();
    std::printf(
          "%s: %zu vertices, %d rays per vertex\n\n"
          "| config | wall s | Mrays/s | bare Embree s | ratio | per-ray ratio | ray s | "
          "integrate s | peak MiB | baseline MiB | output MiB |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|\n",
          path.c_str(), mesh.positions.size(), o->rays);
    for (const auto& c : configs) {
      if (!o->only.empty() && std::find(o->only.begin(), o->only.end(), c.name) == o->only.end())
        continue;
      int fds[2];
      if (pipe(fds) != 0) throw std::runtime_error("pipe failed");
      std::fflush(stdout);
      const pid_t pid = fork();
      if (pid == 0) {
        close(fds[0]);
        std::string text;
        try {
          text = run_config(mesh, c).dump();
        } catch (const std::exception& e) {
          text = nlohmann::json{{"name", c.name}, {"error", e.what()}}.dump();
        }
        const ssize_t w = write(fds[1], text.data(), text.size());
        _exit(w == static_cast<ssize_t>(text.size()) ? 0 : 1);
      }
      close(fds[1]);
      std::string text;
      char buf[4096];
      ssize_t n;
      while ((n = read(fds[0], buf, sizeof buf)) > 0) text.append(buf, static_cast<size_t>(n));
      close(fds[0]);
      int status = 0;
      waitpid(pid, &status, 0);
      nlohmann::json r = text.empty() ? nlohmann::json{{"name", c.name}, {"error", "crashed"}}
                                      : nlohmann::json::parse(text);
      results.push_back(r);
      if (r.contains("error")) {
        std::printf("| %s | error: %s |\n", c.name.c_str(), r["error"].get<std::string>().c_str());
        continue;
      }
      const double mib = 1024.0 * 1024.0;
      // The bare loop casts the direct rays once; a bake with bounces casts more, so the
      // per-ray ratio compares equal ray counts.
      const double ratio = r["seconds"].get<double>() / r["bare_seconds"].get<double>();
      const double ray_factor =
          r["rays"].get<double>() / std::max(1.0, r["bare_rays"].get<double>());
      std::printf("| %s | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.0f | %.0f | %.1f |\n",
                  c.name.c_str(), r["seconds"].get<double>(),
                  r["rays_per_second"].get<double>() * 1e-6, r["bare_seconds"].get<double>(), ratio,
                  ratio / ray_factor, r["ray_seconds"].get<double>(),
                  r["integrate_seconds"].get<double>(), r["peak_memory_bytes"].get<double>() / mib,
                  r["baseline_memory_bytes"].get<double>() / mib,
                  r["output_bytes"].get<double>() / mib);
      std::fflush(stdout);
    }
    out.print({{"mesh", path},
               {"vertices", mesh.positions.size()},
               {"rays_per_vertex", o->rays},
               {"configs", results}});
  });
}

}  // namespace prt::cli

// prt mesh info | generate | subdivide
#include <chrono>
#include <cstdio>
#include <map>

#include "host/cli/commands.h"
#include "host/cli/option_checks.h"
#include "host/core/error.h"
#include "host/mesh/mesh.h"
#include "host/mesh/mesh_gen.h"
#include "host/io/mesh_file.h"
#include "host/mesh/mesh_io.h"
#include "host/mesh/mesh_subdivide.h"
#include "host/mesh/mesh_validate.h"

namespace prt::cli {

nlohmann::json report_json(const ValidationReport& r) {
  nlohmann::json issues = nlohmann::json::array();
  for (const auto& i : r.issues)
    issues.push_back({{"code", i.code},
                      {"severity", i.severity == Severity::Fatal ? "fatal" : "warning"},
                      {"count", i.count},
                      {"message", i.message}});
  return {{"vertices_read", r.vertices},
          {"faces_read", r.faces},
          {"fatal", r.has_fatal()},
          {"issues", issues}};
}

void print_report(const std::string& path, const ValidationReport& r) {
  for (const auto& i : r.issues)
    std::fprintf(stderr, "%s: %s: %s\n", path.c_str(),
                 i.severity == Severity::Fatal ? "error" : "warning", i.message.c_str());
}

namespace {

nlohmann::json bounds_json(const Mesh& m) {
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity());
  Eigen::Vector3f hi = -lo;
  for (const auto& p : m.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  if (m.positions.empty()) lo = hi = Eigen::Vector3f::Zero();
  return {{"min", {lo.x(), lo.y(), lo.z()}},
          {"max", {hi.x(), hi.y(), hi.z()}},
          {"diagonal", (hi - lo).norm()}};
}

SubdivisionScheme parse_scheme(const std::string& s) {
  return s == "butterfly" ? SubdivisionScheme::Butterfly : SubdivisionScheme::Loop;
}

}  // namespace

void register_mesh(CLI::App& app) {
  auto* mesh = app.add_subcommand("mesh", "Mesh loading, validation, generation, subdivision");
  mesh->require_subcommand(1);

  // prt mesh info FILE [--json]
  {
    auto* cmd = mesh->add_subcommand("info", "Counts, bounds and the validation report of a mesh");
    auto path = std::make_shared<std::string>();
    auto json = std::make_shared<bool>(false);
    cmd->add_option("FILE", *path, "Mesh file: OBJ, PLY, OFF, STL, glTF (.gltf, .glb)")->required();
    cmd->add_flag("--json", *json, "Print JSON");
    cmd->callback([path, json] {
      const auto t0 = std::chrono::steady_clock::now();
      LoadedMesh loaded = load_mesh(*path);
      const double secs =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const Mesh& m = loaded.mesh;
      nlohmann::json j = {{"file", *path},
                          {"vertices", m.positions.size()},
                          {"triangles", m.triangles.size()},
                          {"bounds", bounds_json(m)},
                          {"validation", report_json(loaded.report)},
                          {"load_seconds", secs}};
      if (*json) {
        print_json(j);
        return;
      }
      print_report(*path, loaded.report);
      const auto& b = j["bounds"];
      std::printf("%s: %zu vertices, %zu triangles (read %zu vertices, %zu faces) in %.3f s\n",
                  path->c_str(), m.positions.size(), m.triangles.size(), loaded.report.vertices,
                  loaded.report.faces, secs);
      std::printf("bounds: min (%g, %g, %g) max (%g, %g, %g), diagonal %g\n",
                  b["min"][0].get<double>(), b["min"][1].get<double>(), b["min"][2].get<double>(),
                  b["max"][0].get<double>(), b["max"][1].get<double>(), b["max"][2].get<double>(),
                  b["diagonal"].get<double>());
      std::printf("validation: %zu issue(s)%s\n", loaded.report.issues.size(),
                  loaded.report.issues.empty() ? "" : " (listed above)");
    });
  }

  // prt mesh generate KIND -o FILE
  {
    auto* cmd = mesh->add_subcommand("generate", "Write one of the built-in generated meshes");
    auto kind = std::make_shared<std::string>();
    auto out = std::make_shared<std::string>();
    cmd->add_option("KIND", *kind, "sphere, box, plane_occluder or torus")->required();
    cmd->add_option("-o,--output", *out, "Output mesh file (format by extension)")->required();
    cmd->callback([kind, out] {
      check_output("--output", *out, {".obj", ".ply", ".off", ".stl"}, {});
      const Mesh m = make_mesh(*kind);
      save_mesh(*out, m);
      std::printf("%s: %s, %zu vertices, %zu triangles\n", out->c_str(), kind->c_str(),
                  m.positions.size(), m.triangles.size());
    });
  }

  // prt mesh subdivide FILE -o OUT --to N [--scheme loop|butterfly]
  {
    auto* cmd = mesh->add_subcommand("subdivide", "Subdivide a mesh up to a vertex count");
    struct Opts {
      std::string path, out, scheme = "loop";
      std::size_t target = 20000;
      bool json = false;
    };
    auto o = std::make_shared<Opts>();
    cmd->add_option("FILE", o->path, "Input mesh")->required();
    cmd->add_option("-o,--output", o->out, "Output mesh file (format by extension)")->required();
    cmd->add_option("--to", o->target, "Smallest vertex count to reach")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    cmd->add_option("--scheme", o->scheme, "loop (approximating) or butterfly (interpolating)")
        ->check(CLI::IsMember({"loop", "butterfly"}))
        ->capture_default_str();
    cmd->add_flag("--json", o->json, "Print JSON");
    cmd->callback([o] {
      check_output("--output", o->out, {".obj", ".ply", ".off", ".stl"}, {o->path});
      LoadedMesh loaded = load_mesh(o->path);
      if (!o->json) print_report(o->path, loaded.report);
      const auto t0 = std::chrono::steady_clock::now();
      const Mesh m = subdivide_to(loaded.mesh, o->target, parse_scheme(o->scheme));
      const double secs =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      save_mesh(o->out, m);
      if (o->json) {
        print_json({{"input", o->path},
                    {"output", o->out},
                    {"scheme", o->scheme},
                    {"vertices_in", loaded.mesh.positions.size()},
                    {"vertices", m.positions.size()},
                    {"triangles", m.triangles.size()},
                    {"seconds", secs}});
        return;
      }
      std::printf("%s: %zu -> %zu vertices (%s) in %.3f s, written to %s\n", o->path.c_str(),
                  loaded.mesh.positions.size(), m.positions.size(), o->scheme.c_str(), secs,
                  o->out.c_str());
    });
  }
}

}  // namespace prt::cli

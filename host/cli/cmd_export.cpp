// prt export FILE (--npy DIR | --npz FILE.npz | --pifu DIR | --gltf OUT.glb) [options] [--json]
//
//   --npy DIR    a .prtb or .cpca file as .npy arrays (host/io/bake_file.h, cpca_file.h)
//   --npz FILE   a .prtb file as one .npz archive: the --npy arrays and header.npy (the JSON
//                header's UTF-8 bytes as a uint8 array)
//   --mesh MESH  with --npy or --npz from a .prtb: adds index_map.npy, the mesh file's vertices
//                mapped to the baked ones (-1 where the loader dropped one)
//   --pifu DIR   FILE is a mesh file, or a directory of them (batch, resumable): the PIFu /
//                ICON / ECON bounce.npy and face.npy (host/bake/pifu.h, docs/datasets.md)
//   --gltf OUT   a .cpca file as one binary glTF: the mesh with its CPCA attributes and the
//                cluster means and PCA vectors (host/io/gltf_export.h, docs/file-formats.md)
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "host/bake/pifu.h"
#include "host/cli/commands.h"
#include "host/cli/option_checks.h"
#include "host/core/error.h"
#include "host/io/bake_file.h"
#include "host/io/binary_format.h"
#include "host/io/cpca_file.h"
#include "host/io/gltf_export.h"
#include "host/io/npy.h"
#include "host/io/npz.h"
#include "host/mesh/mesh_io.h"

namespace prt::cli {

namespace {

namespace fs = std::filesystem;

struct Opts {
  std::string path, npy, npz, pifu, mesh, gltf;
  int rays = kPifuDefaultN * kPifuDefaultN;
  std::uint64_t seed = 0;
  bool drop_unreferenced = false;
  bool json = false;
};

std::string shape_text(const std::vector<std::size_t>& shape) {
  std::string s;
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? " x " : "") + std::to_string(shape[i]);
  return s;
}

nlohmann::json files_json(const std::vector<NpyExport>& files) {
  nlohmann::json j = nlohmann::json::array();
  for (const NpyExport& e : files)
    j.push_back({{"path", e.path}, {"dtype", e.dtype}, {"shape", e.shape}});
  return j;
}

// ---- --mesh: the input file's vertices to the baked ones ------------------------------------

// The loader's index map of `mesh_path`, after checking that the bake's mesh is that file as
// loaded (the same positions and triangles: no --subdivide-to, no --flip).
std::vector<std::int64_t> checked_index_map(const std::string& mesh_path, const BakeFile& bake) {
  LoadedMesh loaded = load_mesh(mesh_path);
  const std::uint64_t sum = mesh_checksum(loaded.mesh);
  if (sum != bake.header.mesh_checksum)
    throw InputError(mesh_path,
                     "is not the mesh of the bake as loaded (checksum " + binfmt::hex64(sum) +
                         ", the bake's " + binfmt::hex64(bake.header.mesh_checksum) +
                         "): a bake with --subdivide-to or --flip has vertices of its own, "
                         "and no index map to the file");
  return loaded.index_map;
}

NpyArray index_map_array(const std::vector<std::int64_t>& map) {
  return {"index_map.npy", npy::kInt64, {map.size()}, map.empty() ? nullptr : map.data()};
}

// ---- --npz ------------------------------------------------------------------------------------

// The SH convention of every prt transfer (host/core/sh.h), as the .npz header states it.
constexpr const char* kShConvention =
    "real spherical harmonics without the Condon-Shortley phase, orthonormal on the unit "
    "sphere, coefficient index l(l+1)+m, directions in the bake frame (+z up; see 'up')";

nlohmann::json npz_header(const std::string& path, const BakeFile& f, bool index_map) {
  const BakeHeader& h = f.header;
  nlohmann::json options = nlohmann::json::parse(h.options_json, nullptr, false);
  if (options.is_discarded()) options = h.options_json;
  const nlohmann::json albedo =
      options.is_object() && options.contains("albedo") ? options["albedo"] : nlohmann::json();
  return {{"format", "prt-npz"},
          {"version", 1},
          {"source", path},
          {"source_version", h.version},
          {"kind", to_string(h.kind)},
          {"light_order", h.light_order},
          {"exit_order", h.exit_order},
          {"rows", h.rows()},
          {"cols", h.cols()},
          {"channels", h.channels},
          {"vertices", h.vertices},
          {"triangles", h.triangles},
          {"albedo", albedo},
          {"material", h.material},
          {"sh_convention", kShConvention},
          {"up", std::string(1, h.up)},
          {"rays", h.rays},
          {"bounces", h.bounces},
          {"shadows", h.shadows},
          {"seed", h.seed},
          {"projection", h.projection},
          {"mesh_checksum", binfmt::hex64(h.mesh_checksum)},
          {"index_map", index_map},
          {"bake_options", options}};
}

std::vector<NpyExport> export_npz(const Opts& o) {
  if (sniff_file_type(o.path) == "cpca")
    throw InputError(o.path, "--npz exports a .prtb bake file; for a .cpca use --npy DIR");
  const BakeFile f = read_bake(o.path);
  std::vector<NpyArray> arrays = bake_npy_arrays(f);
  std::vector<std::int64_t> map;
  if (!o.mesh.empty()) {
    map = checked_index_map(o.mesh, f);
    arrays.push_back(index_map_array(map));
  }
  const std::string json = npz_header(o.path, f, !o.mesh.empty()).dump(2);
  arrays.push_back({"header.npy", npy::kUint8, {json.size()}, json.data()});
  std::vector<npz::Member> members;
  std::vector<NpyExport> listed;
  for (const NpyArray& a : arrays) {
    members.push_back({a.name, npy::encode(a.dtype, a.data, a.shape)});
    listed.push_back({o.npz + ":" + a.name, a.dtype, a.shape});
  }
  npz::write(o.npz, members);
  return listed;
}

// ---- --npy ------------------------------------------------------------------------------------

std::vector<NpyExport> export_npy_dir(const Opts& o) {
  if (sniff_file_type(o.path) == "cpca") {
    if (!o.mesh.empty())
      throw InputError("--mesh", "applies to a .prtb bake file (" + o.path + " is a .cpca)");
    return export_cpca_npy(read_cpca(o.path), o.npy);
  }
  const BakeFile f = read_bake(o.path);  // read_bake names bad files
  if (o.mesh.empty()) return export_npy(f, o.npy);
  const std::vector<std::int64_t> map = checked_index_map(o.mesh, f);
  return write_npy_set(o.npy, [&](const std::string& dir) {
    std::vector<NpyArray> arrays = bake_npy_arrays(f);
    arrays.push_back(index_map_array(map));
    return binfmt::write_npy_arrays(arrays, dir);
  });
}

// ---- --pifu -----------------------------------------------------------------------------------


// Whether dir holds a complete PIFu export: bounce.npy (V x 9 float64) and face.npy (T x 3
// int64) that read back whole (npy::read checks the data size against the header).
bool pifu_complete(const fs::path& dir) {
  try {
    const npy::Array b = npy::read((dir / "bounce.npy").string());
    const npy::Array f = npy::read((dir / "face.npy").string());
    return b.dtype == npy::kFloat64 && b.shape.size() == 2 && b.shape[1] == kPifuCoeffs &&
           f.dtype == npy::kInt64 && f.shape.size() == 2 && f.shape[1] == 3;
  } catch (const InputError&) {
    return false;
  }
}

struct PifuResult {
  std::size_t file_vertices = 0, rows = 0, triangles = 0;
  double seconds = 0;
  std::vector<NpyExport> files;
};

PifuResult pifu_one(const std::string& mesh_path, const std::string& out_dir, const Opts& o,
                    int n) {
  const auto t0 = std::chrono::steady_clock::now();
  LoadedMesh loaded = load_mesh(mesh_path);
  const Mesh& mesh = loaded.mesh;
  PifuOptions po;
  po.n = n;
  po.seed = o.seed;
  const std::vector<double> bounce = pifu_bounce(mesh, po);
  PifuResult r;
  r.file_vertices = loaded.index_map.size();
  r.triangles = mesh.triangles.size();
  std::vector<double> rows;
  std::vector<std::int64_t> faces(3 * mesh.triangles.size());
  if (o.drop_unreferenced) {
    rows = bounce;
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
      for (int k = 0; k < 3; ++k) faces[3 * t + k] = mesh.triangles[t][k];
  } else {
    // The file's vertex order: row i is the file's vertex i, zero where the loader dropped it.
    std::vector<std::int64_t> file_index(mesh.positions.size(), -1);
    rows.assign(loaded.index_map.size() * kPifuCoeffs, 0.0);
    for (std::size_t i = 0; i < loaded.index_map.size(); ++i) {
      const std::int64_t v = loaded.index_map[i];
      if (v < 0) continue;
      file_index[static_cast<std::size_t>(v)] = static_cast<std::int64_t>(i);
      for (int c = 0; c < kPifuCoeffs; ++c)
        rows[i * kPifuCoeffs + c] = bounce[static_cast<std::size_t>(v) * kPifuCoeffs + c];
    }
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
      for (int k = 0; k < 3; ++k) faces[3 * t + k] = file_index[mesh.triangles[t][k]];
  }
  r.rows = rows.size() / kPifuCoeffs;
  r.files = write_npy_set(out_dir, [&](const std::string& dir) {
    std::vector<NpyArray> arrays = {
        {"bounce.npy", npy::kFloat64, {r.rows, std::size_t{kPifuCoeffs}}, rows.data()},
        {"face.npy", npy::kInt64, {mesh.triangles.size(), 3}, faces.data()}};
    if (o.drop_unreferenced) arrays.push_back(index_map_array(loaded.index_map));
    return binfmt::write_npy_arrays(arrays, dir);
  });
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

// N for a --rays count: their script casts n x n rays.
int pifu_n(int rays) {
  const int n = static_cast<int>(std::lround(std::sqrt(static_cast<double>(std::max(rays, 0)))));
  if (rays < 1 || n * n != rays)
    throw InputError("--rays", std::to_string(rays) +
                                   " is not a square n x n (their script samples n x n "
                                   "directions: 1600 for their default n = 40)");
  return n;
}

void refuse_bake_input(const std::string& path, const std::string& type) {
  throw InputError(path, "is a ." + type +
                             " file, and --pifu computes from the mesh file: prt's bakes use "
                             "their own ray offset, vertex normals and 1/pi normalisation and "
                             "drop unreferenced vertices, so no .prtb holds PIFu's bounce; run "
                             "`prt export MESH --pifu DIR` on the mesh it was baked from (or a "
                             "directory of meshes)");
}

void export_pifu(const Opts& o) {
  const int n = pifu_n(o.rays);
  if (!o.mesh.empty())
    throw InputError("--mesh", "applies to --npy and --npz (--pifu reads FILE as the mesh)");
  std::error_code ec;
  if (!fs::exists(o.path, ec)) throw InputError(o.path, "no such file or directory");
  if (!fs::is_directory(o.path, ec)) {
    if (const std::string type = sniff_file_type(o.path); !type.empty())
      refuse_bake_input(o.path, type);
    const PifuResult r = pifu_one(o.path, o.pifu, o, n);
    if (o.json) {
      print_json({{"input", o.path},
                  {"directory", o.pifu},
                  {"rays", n * n},
                  {"seconds", r.seconds},
                  {"files", files_json(r.files)}});
      return;
    }
    for (const NpyExport& e : r.files)
      std::printf("%s: %s %s\n", e.path.c_str(), e.dtype.c_str(), shape_text(e.shape).c_str());
    std::printf("%s: PIFu bounce of %zu vertices (%zu in the file), %zu triangles, %d rays, "
                "%.2f s\n",
                o.path.c_str(), r.rows, r.file_vertices, r.triangles, n * n, r.seconds);
    return;
  }
  // Batch: every mesh file of the directory (not recursive), in name order, to DIR/<stem>/.
  std::vector<fs::path> meshes;
  for (fs::directory_iterator it(o.path, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_regular_file() && readable_mesh_path(it->path().string())) meshes.push_back(it->path());
  if (ec) throw InputError(o.path, "cannot list the directory: " + ec.message());
  if (meshes.empty())
    throw InputError(o.path, "holds no mesh file (.obj, .ply, .off, .stl, .gltf, .glb)");
  std::sort(meshes.begin(), meshes.end());
  std::map<std::string, fs::path> by_stem;
  for (const fs::path& m : meshes)
    if (auto [it, fresh] = by_stem.emplace(m.stem().string(), m); !fresh)
      throw InputError(m.string(), "has the same name as " + it->second.string() +
                                       ": both would be written to " +
                                       (fs::path(o.pifu) / m.stem()).string());
  std::size_t baked = 0, skipped = 0, failed = 0;
  double seconds = 0;
  nlohmann::json items = nlohmann::json::array();
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    const fs::path out = fs::path(o.pifu) / meshes[i].stem();
    const std::string name = meshes[i].string();
    std::fprintf(stderr, "[%zu/%zu] %s: ", i + 1, meshes.size(), name.c_str());
    if (pifu_complete(out)) {
      ++skipped;
      std::fprintf(stderr, "skipped (%s holds a complete bounce.npy and face.npy)\n",
                   out.string().c_str());
      items.push_back({{"input", name}, {"directory", out.string()}, {"status", "skipped"}});
      continue;
    }
    try {
      const PifuResult r = pifu_one(name, out.string(), o, n);
      ++baked;
      seconds += r.seconds;
      std::fprintf(stderr, "%zu vertices, %zu triangles, %.2f s -> %s\n", r.rows, r.triangles,
                   r.seconds, out.string().c_str());
      items.push_back({{"input", name},
                       {"directory", out.string()},
                       {"status", "baked"},
                       {"seconds", r.seconds},
                       {"files", files_json(r.files)}});
    } catch (const InputError& e) {
      ++failed;
      std::fprintf(stderr, "failed: %s\n", cli_message(e).c_str());
      items.push_back(
          {{"input", name}, {"status", "failed"}, {"error", cli_message(e)}});
    }
  }
  if (o.json)
    print_json({{"input", o.path},
                {"directory", o.pifu},
                {"rays", n * n},
                {"meshes", meshes.size()},
                {"baked", baked},
                {"skipped", skipped},
                {"failed", failed},
                {"seconds", seconds},
                {"items", items}});
  else
    std::printf("%s: %zu meshes: %zu baked (%.2f s), %zu skipped (already complete), %zu "
                "failed -> %s\n",
                o.path.c_str(), meshes.size(), baked, seconds, skipped, failed, o.pifu.c_str());
  if (failed > 0)
    throw InputError(o.path, std::to_string(failed) + " of " + std::to_string(meshes.size()) +
                                 " meshes failed (listed above); rerun to retry them");
}

// --gltf: the .cpca file as one .glb.
void export_gltf(const Opts& o) {
  if (lower_extension(o.gltf) != ".glb")
    throw InputError::value("gltf", "'" + o.gltf +
                                        "' does not end in .glb: the export is a binary glTF "
                                        "file (one .glb, buffers inside)");
  if (sniff_file_type(o.path) != "cpca")
    throw InputError(o.path, "is not a .cpca compressed file; --gltf exports the CPCA model of a "
                             ".cpca file (run prt compress first)");
  export_cpca_gltf(read_cpca(o.path), o.gltf);
  const auto bytes = fs::file_size(o.gltf);
  if (o.json)
    print_json({{"input", o.path}, {"gltf", o.gltf}, {"bytes", bytes}});
  else
    std::printf("%s: %ju bytes written to %s\n", o.path.c_str(),
                static_cast<std::uintmax_t>(bytes), o.gltf.c_str());
}

}  // namespace

void register_export(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "export",
      "Convert a bake (.prtb) or compressed (.cpca) file to NumPy .npy or .npz arrays, or a "
      "mesh (or a directory of meshes) to PIFu's bounce.npy and face.npy, or a .cpca file to a "
      "binary glTF (.glb) with its CPCA data");
  auto o = std::make_shared<Opts>();
  cmd->add_option("FILE", o->path,
                  "A .prtb or .cpca file (recognised by its magic number); with --pifu a mesh "
                  "file or a directory of mesh files")
      ->required();
  auto* npy_opt = cmd->add_option(
      "--npy", o->npy,
      "Directory for the .npy files (created if needed): positions, normals, tangents, "
      "bitangents, indices, then transfer (.prtb) or cluster_ids, weights, means, basis, "
      "pca_counts, vertex_error (.cpca); index_map with --mesh");
  auto* npz_opt = cmd->add_option(
      "--npz", o->npz,
      "One .npz archive (numpy.load) of a .prtb: the --npy arrays and header.npy, the JSON "
      "header as uint8 bytes");
  auto* pifu_opt = cmd->add_option(
      "--pifu", o->pifu,
      "Directory for PIFu/ICON/ECON's bounce.npy (V x 9 float64) and face.npy (T x 3 int64), "
      "computed from the mesh FILE as their prt_util.py does; FILE a directory: one "
      "subdirectory per mesh, meshes already complete skipped (docs/datasets.md)");
  auto* gltf_opt = cmd->add_option(
      "--gltf", o->gltf,
      "Binary glTF file to write (.cpca only): the mesh with _CLUSTER and _PCA_WEIGHTS_* "
      "attributes and the cluster means and PCA vectors (docs/file-formats.md, glTF export)");
  npy_opt->excludes(npz_opt)->excludes(pifu_opt)->excludes(gltf_opt);
  npz_opt->excludes(pifu_opt)->excludes(gltf_opt);
  pifu_opt->excludes(gltf_opt);
  cmd->add_option("--mesh", o->mesh,
                  "With --npy or --npz: the mesh file the .prtb was baked from; adds "
                  "index_map.npy (int64, one per file vertex: its baked index or -1)");
  cmd->add_option("--rays", o->rays,
                  "With --pifu: directions per vertex, a square n x n (their default 1600, "
                  "n = 40)")
      ->capture_default_str();
  cmd->add_option("--seed", o->seed, "With --pifu: the seed of the direction jitter")
      ->capture_default_str();
  cmd->add_flag("--drop-unreferenced", o->drop_unreferenced,
                "With --pifu: rows for the used vertices only, renumbered (as older versions of "
                "their pipeline load meshes), and index_map.npy");
  cmd->add_flag("--json", o->json, "Print JSON");
  cmd->callback([o, cmd] {
    const bool pifu = !o->pifu.empty();
    if (o->npy.empty() && o->npz.empty() && !pifu && o->gltf.empty())
      throw InputError("export", "give one of --npy DIR, --npz FILE, --pifu DIR, --gltf OUT.glb");
    if (!pifu) {
      for (const char* flag : {"--rays", "--seed", "--drop-unreferenced"})
        if (cmd->count(flag) > 0) throw InputError(flag, "applies to --pifu only");
    }
    if (pifu) return export_pifu(*o);
    if (!o->gltf.empty()) return export_gltf(*o);
    const std::vector<NpyExport> written = o->npz.empty() ? export_npy_dir(*o) : export_npz(*o);
    const std::string target = o->npz.empty() ? o->npy : o->npz;
    if (o->json) {
      print_json({{"input", o->path},
                  {o->npz.empty() ? "directory" : "archive", target},
                  {"files", files_json(written)}});
      return;
    }
    for (const NpyExport& e : written)
      std::printf("%s: %s %s\n", e.path.c_str(), e.dtype.c_str(), shape_text(e.shape).c_str());
    std::printf("%s: %zu %s written to %s\n", o->path.c_str(), written.size(),
                o->npz.empty() ? "files" : "arrays", target.c_str());
  });
}

}  // namespace prt::cli

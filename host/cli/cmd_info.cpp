// prt info FILE [--json] | prt export FILE (--npy DIR | --gltf OUT.glb) [--json]
//
// Declarations for host/cli/commands.h (the lead adds them there, and the calls in main.cpp):
//   void register_info(CLI::App& app);    // prt info: header and statistics of a .prtb file
//   void register_export(CLI::App& app);  // prt export: a .prtb file to NumPy .npy files
//
// `prt info` identifies the file by its magic number, not its extension: kFormats below is the
// one dispatch point, and a new format (the .cpca compressed transfer) adds a row there.
#include <cmath>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "host/io/bake_file.h"
#include "host/io/binary_format.h"
#include "host/cpca/coherence.h"
#include "host/cpca/cpca.h"
#include "host/cpca/supercluster.h"
#include "host/io/cpca_file.h"
#include "host/io/gltf_export.h"
#include "host/cli/commands.h"
#include "host/core/error.h"

namespace prt::cli {

void register_info(CLI::App& app);
void register_export(CLI::App& app);

namespace {

// The most magic bytes any known format needs to be recognised.
constexpr std::size_t kMaxMagicBytes = 16;

using binfmt::hex64;  // "0x%016llx", shared with the file readers

std::string shape_text(const std::vector<std::size_t>& shape) {
  std::string s;
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? " x " : "") + std::to_string(shape[i]);
  return s;
}

// The first bytes of a file (fewer if it is shorter). InputError(path, ...) if it cannot be read.
std::string read_magic(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw InputError(path, "is a directory");
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw InputError(path, std::string("cannot open: ") + std::strerror(errno));
  char buf[kMaxMagicBytes];
  ssize_t n = 0;
  do n = ::read(fd, buf, sizeof buf);
  while (n < 0 && errno == EINTR);
  const int err = errno;
  ::close(fd);
  if (n < 0) throw InputError(path, std::string("cannot read: ") + std::strerror(err));
  return std::string(buf, static_cast<std::size_t>(n));
}

// ---- .prtb -----------------------------------------------------------------------------------

const char* kind_description(TransferKind kind) {
  switch (kind) {
    case TransferKind::Diffuse: return "diffuse transfer vectors";
    case TransferKind::Exit: return "exiting-radiance transfer matrices";
    case TransferKind::Incident: return "transferred incident radiance matrices";
  }
  return "unknown";
}

// An options string as stored in a header: normally a JSON object, shown as one; the raw text
// when it does not parse.
nlohmann::json json_or_text(const std::string& text) {
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  return j.is_discarded() ? nlohmann::json(text) : j;
}

// The fields both file headers carry for the transfer they describe (BakeHeader, CpcaHeader).
template <typename Header>
nlohmann::json transfer_fields(const std::string& path, const char* format, const Header& h) {
  std::error_code ec;
  const auto file_bytes = std::filesystem::file_size(path, ec);
  return {{"file", path},
          {"format", format},
          {"version", h.version},
          {"kind", to_string(h.kind)},
          {"vertices", h.vertices},
          {"triangles", h.triangles},
          {"channels", h.channels},
          {"light_order", h.light_order},
          {"exit_order", h.exit_order},
          {"rows", h.rows()},
          {"cols", h.cols()},
          {"material", h.material},
          {"up", std::string(1, h.up)},
          {"mesh_checksum", hex64(h.mesh_checksum)},
          {"file_bytes", ec ? nlohmann::json(nullptr) : nlohmann::json(file_bytes)}};
}

nlohmann::json bake_json(const std::string& path, const BakeFile& f, const TransferStats& s) {
  const BakeHeader& h = f.header;
  const bool empty = s.values == 0;
  nlohmann::json j = transfer_fields(path, "prtb", h);
  j.update({{"rays", h.rays},
            {"bounces", h.bounces},
            {"shadows", h.shadows},
            {"seed", h.seed},
            {"projection", h.projection},
            {"options", json_or_text(h.options_json)},
            {"payload_bytes", bake_payload_bytes(h)},
            {"transfer",
             {{"values", s.values},
              {"min", empty ? nlohmann::json(nullptr) : nlohmann::json(s.min)},
              {"max", empty ? nlohmann::json(nullptr) : nlohmann::json(s.max)},
              {"mean", empty ? nlohmann::json(nullptr) : nlohmann::json(s.mean)},
              {"rms", empty ? nlohmann::json(nullptr) : nlohmann::json(s.rms)},
              {"coeff0_mean", s.coeff0_mean},
              {"zero_vertices", s.zero_vertices}}}});
  return j;
}

void info_bake(const std::string& path, bool json) {
  const BakeFile f = read_bake(path);
  const TransferStats s = transfer_stats(f);
  const nlohmann::json j = bake_json(path, f, s);
  if (json) {
    print_json(j);
    return;
  }
  const BakeHeader& h = f.header;
  std::printf("%s: .prtb version %u, %s bytes (payload %llu bytes)\n", path.c_str(), h.version,
              j["file_bytes"].is_null()
                  ? "?"
                  : std::to_string(j["file_bytes"].get<std::uint64_t>()).c_str(),
              static_cast<unsigned long long>(bake_payload_bytes(h)));
  std::printf("kind: %s (%s), %u channel%s, %u x %u per vertex and channel (light order %u",
              to_string(h.kind), kind_description(h.kind), h.channels, h.channels == 1 ? "" : "s",
              h.rows(), h.cols(), h.light_order);
  if (h.kind == TransferKind::Exit) std::printf(", exit order %u", h.exit_order);
  std::printf(")\n");
  std::printf("mesh: %u vertices, %u triangles, checksum %s, up axis %c\n", h.vertices, h.triangles,
              hex64(h.mesh_checksum).c_str(), h.up);
  std::printf("bake: %u rays, %u bounce%s, shadows %s, seed %llu\n", h.rays, h.bounces,
              h.bounces == 1 ? "" : "s", h.shadows ? "on" : "off",
              static_cast<unsigned long long>(h.seed));
  std::printf("material: %s\nprojection: %s\n", h.material.empty() ? "(none)" : h.material.c_str(),
              h.projection.empty() ? "(none)" : h.projection.c_str());
  std::printf("options: %s\n", h.options_json.empty() ? "(none)" : h.options_json.c_str());
  if (s.values == 0) {
    std::printf("transfer: empty\n");
    return;
  }
  std::printf("transfer: %llu values, min %.6g, max %.6g, mean %.6g, rms %.6g\n",
              static_cast<unsigned long long>(s.values), s.min, s.max, s.mean, s.rms);
  std::printf("coefficient 0 mean per channel:");
  for (double c : s.coeff0_mean) std::printf(" %.6g", c);
  std::printf("\nzero vertices (transfer exactly 0 in every channel): %llu of %u\n",
              static_cast<unsigned long long>(s.zero_vertices), h.vertices);
}

// ---- .cpca -----------------------------------------------------------------------------------

nlohmann::json cpca_json(const std::string& path, const CpcaFile& f) {
  const CpcaHeader& h = f.header;
  const double stored = cpca::storage_floats(f.model);
  const double full = static_cast<double>(f.model.points) * static_cast<double>(f.model.dims);
  double average_pca = 0;
  for (std::uint32_t id : f.model.assignment) average_pca += f.model.pca_count[id];
  if (f.model.points > 0) average_pca /= static_cast<double>(f.model.points);
  // Recompute the error from the stored per-vertex errors, as a consistency figure beside the
  // header's (they agree to float rounding of the per-vertex values).
  double vertex_error_sum = 0;
  for (float e : f.vertex_error) vertex_error_sum += e;
  // Section 5: the draw figures of the per-cluster loop and of the stored superclusters.
  const std::uint32_t* triangles = f.mesh.triangle_indices();
  const std::size_t t_count = f.mesh.triangles.size();
  const double overdraw = cpca::overdraw(f.model.assignment, triangles, t_count);
  std::vector<char> used(f.model.clusters, 0);
  for (const auto& t : f.mesh.triangles)
    for (std::uint32_t v : t) used[f.model.assignment[v]] = 1;
  std::size_t clusters_drawn = 0;
  for (char u : used) clusters_drawn += u;
  nlohmann::json draw = {
      {"triangles", t_count},
      {"multipass",
       {{"draws", 1 + clusters_drawn},
        {"triangles_drawn",
         static_cast<std::size_t>(std::llround(overdraw * static_cast<double>(t_count)))},
        {"overdraw", overdraw}}},
      {"coherence",
       {{"bound", h.coherence},
        {"overdraw_before", h.overdraw_before_coherence},
        {"overdraw_after", overdraw},
        {"squared_error_before", h.error_before_coherence},
        {"squared_error_after", h.squared_error},
        {"relative_rise",
         h.error_before_coherence > 0 ? h.squared_error / h.error_before_coherence - 1 : 0.0}}}};
  if (h.superclusters > 0) {
    const cpca::SuperclusterStats s =
        cpca::supercluster_stats(f.model.assignment, f.supercluster_of, triangles, t_count);
    draw["supercluster"] = {{"superclusters", s.superclusters},
                            {"max_clusters_per_draw", h.max_clusters_per_draw},
                            {"largest", s.largest},
                            {"draws", 1 + s.superclusters},
                            {"triangles_drawn", s.triangles_drawn},
                            {"overdraw", s.overdraw}};
  } else {
    draw["supercluster"] = nullptr;
  }
  nlohmann::json j = transfer_fields(path, "cpca", h);
  j.update({{"dims", h.dims()},
            {"bake",
             {{"rays", h.rays},
              {"bounces", h.bounces},
              {"shadows", h.shadows},
              {"projection", h.projection},
              {"options", json_or_text(h.bake_options_json)}}},
            {"method", cpca::to_string(h.method)},
            {"adaptive", h.adaptive},
            {"clusters", h.clusters},
            {"max_pca", h.max_pca},
            {"pca", h.adaptive ? nlohmann::json(f.model.pca_count) : nlohmann::json(h.max_pca)},
            {"average_pca", average_pca},
            {"cluster_sizes", f.cluster_size},
            {"iterations", h.iterations},
            {"seed", h.seed},
            {"squared_error", h.squared_error},
            {"data_squared_norm", h.data_squared_norm},
            {"relative_error", h.relative_error},
            {"vertex_error_sum", vertex_error_sum},
            {"storage_floats", stored},
            {"uncompressed_floats", full},
            {"compression_ratio", stored > 0 ? full / stored : 0.0},
            {"seconds", h.seconds},
            {"has_uncompressed", h.has_reference},
            {"draw", draw},
            {"options", json_or_text(h.options_json)}});
  return j;
}

void info_cpca(const std::string& path, bool json) {
  const CpcaFile f = read_cpca(path);
  const nlohmann::json j = cpca_json(path, f);
  if (json) {
    print_json(j);
    return;
  }
  const CpcaHeader& h = f.header;
  std::printf("%s: .cpca version %u, %s bytes\n", path.c_str(), h.version,
              j["file_bytes"].is_null()
                  ? "?"
                  : std::to_string(j["file_bytes"].get<std::uint64_t>()).c_str());
  std::printf("source: %s (%s), %u channel%s, %u x %u per vertex and channel, material %s\n",
              to_string(h.kind), kind_description(h.kind), h.channels, h.channels == 1 ? "" : "s",
              h.rows(), h.cols(), h.material.empty() ? "(none)" : h.material.c_str());
  std::printf("mesh: %u vertices, %u triangles, checksum %s, up axis %c\n", h.vertices, h.triangles,
              hex64(h.mesh_checksum).c_str(), h.up);
  std::printf(
      "compression: %s%s, %u clusters, n' %s%.2f (max %u), %u iteration%s, %.2f s, "
      "seed %llu\n",
      cpca::to_string(h.method), h.adaptive ? " adaptive" : "", h.clusters,
      h.adaptive ? "average " : "", j["average_pca"].get<double>(), h.max_pca, h.iterations,
      h.iterations == 1 ? "" : "s", h.seconds, static_cast<unsigned long long>(h.seed));
  std::printf("error: squared %.6g, relative %.4e (of |data|^2 = %.6g)\n", h.squared_error,
              h.relative_error, h.data_squared_norm);
  std::printf("storage: %.0f floats against %.0f uncompressed (%.1fx)%s\n",
              j["storage_floats"].get<double>(), j["uncompressed_floats"].get<double>(),
              j["compression_ratio"].get<double>(),
              h.has_reference ? "; the uncompressed transfer is stored too" : "");
  const nlohmann::json& d = j["draw"];
  const nlohmann::json& mp = d["multipass"];
  std::printf("multipass draw: %zu draws, %zu triangles drawn, overdraw %.4f\n",
              mp["draws"].get<std::size_t>(), mp["triangles_drawn"].get<std::size_t>(),
              mp["overdraw"].get<double>());
  if (h.coherence > 0)
    std::printf("coherence: W %g: overdraw %.4f -> %.4f, squared error %.6g -> %.6g (%+.3f%%)\n",
                h.coherence, h.overdraw_before_coherence, mp["overdraw"].get<double>(),
                h.error_before_coherence, h.squared_error,
                100 * d["coherence"]["relative_rise"].get<double>());
  else
    std::printf("coherence: none (prt compress --coherence W)\n");
  if (d["supercluster"].is_null()) {
    std::printf(
        "superclusters: none (prt compress --max-clusters-per-draw K; the renderer's "
        "supercluster mode groups at load)\n");
  } else {
    const nlohmann::json& sc = d["supercluster"];
    std::printf(
        "superclusters: %zu of at most %u clusters (largest %zu): %zu draws, %zu "
        "triangles drawn, overdraw %.4f\n",
        sc["superclusters"].get<std::size_t>(), h.max_clusters_per_draw,
        sc["largest"].get<std::size_t>(), sc["draws"].get<std::size_t>(),
        sc["triangles_drawn"].get<std::size_t>(), sc["overdraw"].get<double>());
  }
}

// ---- Dispatch by magic -------------------------------------------------------------------------

struct KnownFormat {
  const char* name;
  std::string_view magic;
  void (*info)(const std::string& path, bool json);
};

// Every format `prt info` and `prt export` know.
const KnownFormat kFormats[] = {
    {"prtb", std::string_view(kBakeMagic, kBakeMagicBytes), info_bake},
    {"cpca", std::string_view(kCpcaMagic, kCpcaMagicBytes), info_cpca},
};

}  // namespace

void register_info(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "info", "Header and statistics of a bake file (.prtb) or a compressed file (.cpca)");
  auto path = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  cmd->add_option("FILE", *path, "A .prtb or .cpca file (recognised by its magic number)")
      ->required();
  cmd->add_flag("--json", *json, "Print JSON");
  cmd->callback([path, json] {
    const std::string head = read_magic(*path);
    for (const KnownFormat& format : kFormats)
      if (head.size() >= format.magic.size() &&
          head.compare(0, format.magic.size(), format.magic) == 0)
        return format.info(*path, *json);
    // A file cut inside the magic: let the matching reader report the truncation.
    for (const KnownFormat& format : kFormats)
      if (!head.empty() && format.magic.compare(0, head.size(), head) == 0)
        return format.info(*path, *json);
    if (head.empty())
      throw InputError(*path,
                       "empty file (0 bytes): neither a .prtb bake file nor a .cpca "
                       "compressed file");
    std::string hex;
    char byte[4];
    for (std::size_t i = 0; i < std::min<std::size_t>(head.size(), 8); ++i) {
      std::snprintf(byte, sizeof byte, i ? " %02x" : "%02x", static_cast<unsigned char>(head[i]));
      hex += byte;
    }
    throw InputError(*path,
                     "neither a .prtb bake file nor a .cpca compressed file; it starts " + hex);
  });
}

void register_export(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "export",
      "Convert a bake (.prtb) or compressed (.cpca) file to NumPy .npy arrays, or a .cpca file "
      "to a binary glTF (.glb) with its CPCA data");
  struct Opts {
    std::string path, npy, gltf;
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("FILE", o->path, "A .prtb or .cpca file (recognised by its magic number)")
      ->required();
  auto* npy = cmd->add_option(
      "--npy", o->npy,
      "Directory for the .npy files (created if needed): positions, normals, "
      "tangents, bitangents, indices, then transfer (.prtb) or cluster_ids, weights, "
      "means, basis, pca_counts, vertex_error (.cpca)");
  auto* gltf = cmd->add_option(
      "--gltf", o->gltf,
      "Binary glTF file to write (.cpca only): the mesh with _CLUSTER and _PCA_WEIGHTS_* "
      "attributes and the cluster means and PCA vectors (docs/file-formats.md, glTF export)");
  npy->excludes(gltf);
  gltf->excludes(npy);
  cmd->add_flag("--json", o->json, "Print JSON");
  cmd->callback([o] {
    if (o->npy.empty() && o->gltf.empty())
      throw InputError::value("npy", "give --npy DIR or --gltf OUT.glb (one is required)");
    const std::string type = sniff_file_type(o->path);
    if (!o->gltf.empty()) {
      std::string ext = std::filesystem::path(o->gltf).extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(),
                     [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      if (ext != ".glb")
        throw InputError::value("gltf", "'" + o->gltf +
                                            "' does not end in .glb: the export is a binary "
                                            "glTF file (one .glb, buffers inside)");
      if (type != "cpca")
        throw InputError(o->path, "is not a .cpca compressed file; --gltf exports the CPCA "
                                  "model of a .cpca file (run prt compress first)");
      export_cpca_gltf(read_cpca(o->path), o->gltf);
      const auto bytes = std::filesystem::file_size(o->gltf);
      if (o->json)
        print_json({{"input", o->path}, {"gltf", o->gltf}, {"bytes", bytes}});
      else
        std::printf("%s: %ju bytes written to %s\n", o->path.c_str(),
                    static_cast<std::uintmax_t>(bytes), o->gltf.c_str());
      return;
    }
    const std::vector<NpyExport> written =
        type == "cpca" ? export_cpca_npy(read_cpca(o->path), o->npy)
                       : export_npy(read_bake(o->path), o->npy);  // read_bake names bad files
    if (o->json) {
      nlohmann::json files = nlohmann::json::array();
      for (const NpyExport& e : written)
        files.push_back({{"path", e.path}, {"dtype", e.dtype}, {"shape", e.shape}});
      print_json({{"input", o->path}, {"directory", o->npy}, {"files", files}});
      return;
    }
    for (const NpyExport& e : written)
      std::printf("%s: %s %s\n", e.path.c_str(), e.dtype.c_str(), shape_text(e.shape).c_str());
    std::printf("%s: %zu files written to %s\n", o->path.c_str(), written.size(), o->npy.c_str());
  });
}

}  // namespace prt::cli

// The compressed transfer file (.cpca): a CPCA model (host/cpca/cpca.h) of a bake's transfer with
// the mesh it belongs to, everything the renderer needs (docs/architecture.md: the viewer reads only
// this file). The byte layout is documented in docs/file-formats.md (versioned, little-endian,
// checksummed), in the style of the .prtb file (host/io/bake_file.h).
//
// In short: magic "PRTCPCA\0", version, header section (fixed fields, the source bake's
// description, length-prefixed strings) with a CRC-32, payload (mesh, cluster means and PCA
// vectors, per-vertex ids and weights, per-cluster sizes, n' and errors, per-vertex squared
// error, optionally the uncompressed transfer) with a CRC-32.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "host/io/bake_file.h"
#include "host/cpca/cpca.h"
#include "host/mesh/mesh.h"

namespace prt {

// The first 8 bytes of every .cpca file: "PRTCPCA" and a NUL.
inline constexpr char kCpcaMagic[] = "PRTCPCA";
inline constexpr std::size_t kCpcaMagicBytes = sizeof kCpcaMagic;
// The version written, and the oldest read: version 1 has no up axis field (it reads as 'z');
// versions 1 and 2 have no supercluster and coherence fields (they read as none); versions 1 to
// 3 have no albedo flag and no per-vertex albedo (they read as none: unit albedo).
inline constexpr std::uint32_t kCpcaVersion = 4;
inline constexpr std::uint32_t kFirstCpcaVersionWithAlbedo = 4;
inline constexpr std::uint32_t kOldestCpcaVersion = 1;

struct CpcaHeader {
  std::uint32_t version = kCpcaVersion;  // set by read_cpca; write_cpca writes kCpcaVersion
  // The source bake (host/io/bake_file.h BakeHeader): what one point of the model means.
  TransferKind kind = TransferKind::Diffuse;
  std::uint32_t vertices = 0, triangles = 0;
  std::uint32_t channels = 1, light_order = 0, exit_order = 0;
  std::uint32_t rays = 0, bounces = 0;
  bool shadows = true;
  char up = 'z';                    // the bake's up axis (BakeHeader::up; version 1: 'z')
  bool albedo = false;              // BakeHeader::albedo: mesh.albedo stored (version >= 4)
  std::uint64_t mesh_checksum = 0;  // of the stored mesh, as in the .prtb
  std::string material, projection;
  std::string bake_options_json;  // the source bake's options_json
  // The compression.
  cpca::Method method = cpca::Method::Iterative;
  bool adaptive = false;
  std::uint32_t clusters = 0;  // K' (model.clusters)
  std::uint32_t max_pca = 0;   // model.max_pca
  std::uint32_t iterations = 0;
  std::uint64_t seed = 0;
  double squared_error = 0, data_squared_norm = 0, relative_error = 0, seconds = 0;
  std::string options_json;    // every compress option
  bool has_reference = false;  // the uncompressed transfer is stored too
  // Section 5 of the paper (host/cpca/coherence.h, host/cpca/supercluster.h); version >= 3.
  std::uint32_t superclusters = 0;          // S: 0 without superclusters
  std::uint32_t max_clusters_per_draw = 0;  // the budget they were grouped under (0 when S = 0)
  double coherence = 0;                     // W of `prt compress --coherence` (0: off)
  double error_before_coherence = 0;        // squared error before coherence (= squared_error
                                            // when off)
  double overdraw_before_coherence = 1;     // mean distinct clusters per triangle, before it
  // Point dimension D = channels x rows x cols (rows, cols as BakeHeader's).
  std::uint32_t rows() const;
  std::uint32_t cols() const;
  std::uint64_t dims() const;
};

struct CpcaFile {
  CpcaHeader header;
  Mesh mesh;  // positions, triangles, normals, tangents, bitangents, albedo (header.albedo)
  cpca::Model model;                        // points = vertices, dims = header.dims()
  std::vector<std::uint32_t> cluster_size;  // K'
  std::vector<double> cluster_error;        // K': squared error per cluster
  std::vector<float> vertex_error;          // V: |x_p - x~_p|^2 (the viewer's heat map)
  std::vector<float> reference;             // V x D when header.has_reference, else empty
  std::vector<std::uint32_t> supercluster_of;  // K' supercluster ids when header.superclusters
};

// Floats of one CPCA point for a bake: channels x rows x cols, one vertex's transfer with its
// colour channels concatenated (docs/cpca.md, Colour channels).
std::size_t cpca_point_dims(const BakeHeader& header);

// cpca::compress of a bake's transfer, one point per vertex (cpca_point_dims floats each),
// shared when `share` is given. The one place that says how a bake becomes CPCA data; same
// errors as cpca::compress.
cpca::Model compress_bake(const BakeFile& bake, const cpca::Options& options,
                          cpca::Stats* stats = nullptr, const cpca::Progress& progress = {},
                          cpca::CpcaShare* share = nullptr);

// Builds a CpcaFile from a bake and its model (header fields copied from the bake, the options
// and the stats; options_json written from `options`). vertex_error_p = |x_p - x~_p|^2 with
// x~_p = x_0 + sum_{i < n'} w_p^i x_i evaluated in double from the float model (the same
// reconstruction as cpca::reconstruct, computed inline), rounded to float. cluster_size,
// cluster_error, squared_error, data_squared_norm and relative_error are copied from `stats`;
// stats without per-cluster figures (cluster_size and cluster_error both empty, e.g. Stats{})
// have all five recomputed from the assignment and the double errors. keep_reference stores the
// bake's transfer too. InternalError when the model does not match the bake's sizes, has an
// id >= K' or an n'_k outside [0, max_pca], or the result would not pass write_cpca's checks.
CpcaFile make_cpca_file(const BakeFile& bake, const cpca::Model& model, const cpca::Stats& stats,
                        const cpca::Options& options, bool keep_reference);
// The same file, taking over the bake's mesh and transfer (the reference, with keep_reference)
// and the model instead of copying them: bake is left empty, and no input is held twice.
CpcaFile make_cpca_file(BakeFile&& bake, cpca::Model&& model, const cpca::Stats& stats,
                        const cpca::Options& options, bool keep_reference);

// Writes atomically (host/io/atomic_file.h); nothing is left at `path` on failure.
// InputError(path, ...) for I/O failures; InternalError for a file whose sizes disagree with its
// header, an invalid header (the .prtb rules for the bake fields, method, max_pca <= kMaxPca,
// K' <= vertices, finite non-negative figures), non-finite values, an id >= K', n'_k > max_pca,
// a non-zero padding entry in basis or weights, negative errors, cluster_size entries that are
// not the id counts, a mesh without frames, a mesh checksum mismatch, or superclusters that are
// not a grouping of the K' clusters into S groups (every id < S used, none larger than
// max_clusters_per_draw, 1 <= max_clusters_per_draw <= K' when S > 0, both 0 otherwise), or
// coherence figures that are negative or not finite (overdraw below 1).
void write_cpca(const std::string& path, const CpcaFile& file);

// Reads and verifies everything write_cpca checks: InputError(path, problem) for a file that is
// not a .cpca file, a version outside [kOldestCpcaVersion, kCpcaVersion], an unknown up axis,
// truncation (expected and actual size), a checksum mismatch (corrupted), inconsistent values.
// A file read without error satisfies every invariant above.
CpcaFile read_cpca(const std::string& path);

// Writes NumPy .npy files into dir: positions, normals, tangents, bitangents (V x 3 f4),
// indices (T x 3 u4), cluster_ids (V u4), weights (V x max_pca f4), means (K' x D' f4),
// basis (K' x max_pca x D' f4), pca_counts (K' u4), vertex_error (V f4), and reference
// (V x D' f4) when present, where D' is the shape channels x rows x cols (so means has shape
// K' x channels x rows x cols). Returned in that order.
std::vector<NpyExport> export_cpca_npy(const CpcaFile& file, const std::string& dir);

// Recognises the file type from its first 8 bytes: "prtb", "cpca", or "" for anything else
// (including a file shorter than 8 bytes). InputError(path, ...) when it cannot be opened.
std::string sniff_file_type(const std::string& path);

}  // namespace prt

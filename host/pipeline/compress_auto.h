// prt bake --auto with a .cpca output: the cluster and PCA counts for the target.
//
// The compression gets the error share E/2 of the auto plan (host/pipeline/bake_auto.h): the
// transfer's relative squared CPCA error |X - X~|^2 / |X|^2 <= (E/2)^2, which bounds the
// radiance's relative RMS error under any lighting whose energy spreads like the transfer's
// (docs/tradeoff.md measures it under the plan's environment). Candidate cluster counts m_c are
// kAutoClusterCandidates up to points / kAutoMinPointsPerCluster (1 for tiny meshes); for each,
// iterative CPCA with adaptive n' per cluster adds PCA vectors until that target is met
// (host/cpca/cpca.h target_error), up to min(D, the renderer's gl::kMaxRendererPca = 16) per cluster
// so the file can be drawn. The search starts at the largest count and walks down while the
// candidates meet the target and their storage (host/cpca/cpca.h storage_floats: means, vectors, ids,
// weights: the paper's measure of the compressed size, proportional to what the renderer reads
// and to the CPU's per-frame constants) falls; it stops at the first miss or rise (with n'
// capped, fewer clusters never reach a lower error, and small counts are the slowest to
// compress). When the largest ladder count misses, points / kAutoMinPointsPerCluster clusters
// are tried. The kept model is the meeting candidate with the least storage, or, when none
// meets, the one with the least error, and the reason says so.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "host/io/bake_file.h"
#include "host/pipeline/bake_auto.h"
#include "host/cpca/cpca.h"

namespace prt::pipeline {

inline constexpr std::size_t kAutoClusterCandidates[] = {16, 64, 256, 1024, 4096};
inline constexpr std::size_t kAutoMinPointsPerCluster = 16;
// The compression's radiance error is measured at this many (vertex, view) pairs
// (host/pipeline/measure.h compression_radiance_error), and warned about when it exceeds its share
// by more than this factor (its transfer-space target bounds it only on average).
inline constexpr std::size_t kAutoCompressionSamples = 2048;
inline constexpr double kAutoCompressionSlack = 1.25;

struct AutoCompressionCandidate {
  std::size_t clusters = 0;  // requested m_c
  double average_pca = 0, relative_error = 0, storage_floats = 0, seconds = 0;
  bool meets = false;  // relative_error <= target
};

struct AutoCompression {
  cpca::Options options;  // of the kept candidate
  cpca::Model model;
  cpca::Stats stats;
  std::vector<AutoCompressionCandidate> tried;
  std::vector<AutoChoice> choices;  // "--clusters" and "--pca", with reasons
  double target = 0;                // the relative squared error goal, (E/2)^2
};

// InputError::value("target_error", ...) unless 0 < E < 1; InputError("bake", ...) for a bake
// without vertices. `progress` gets each candidate's compression phases. `share` is the
// compression's part of the budget as a relative RMS error (the target is share^2); 0 means
// E/2 (bake_auto.h AutoPlan::compression_share gives the plan's).
AutoCompression plan_auto_compression(const BakeFile& bake, double target_error,
                                      const cpca::Progress& progress = {}, double share = 0);

}  // namespace prt::pipeline

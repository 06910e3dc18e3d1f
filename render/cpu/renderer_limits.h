// The GL renderer's limits, without GL: what the planners (host/pipeline) and the command line
// check a file against before it reaches render/gl.
#pragma once

#include <cstddef>

#include "render/cpu/lobe.h"

namespace prt::gl {

inline constexpr int kMaxExitOrder = 8;     // 64 rows
inline constexpr int kMaxRendererPca = 16;  // four vec4 weight attributes
// The highest SH order the shaders evaluate: exit files up to kMaxExitOrder, incident files up
// to their light order, at most render::kMaxIncidentOrder.
inline constexpr int kMaxShaderOrder =
    kMaxExitOrder > render::kMaxIncidentOrder ? kMaxExitOrder : render::kMaxIncidentOrder;

// Bytes of one cluster's constants in the multi-pass and supercluster uniform blocks (the vec4
// layout of render/gl/gl_renderer.h): terms vec4s for rows = 1 (diffuse), terms x 3 x
// ceil(rows / 4) vec4s otherwise; terms = max_pca + 1.
inline constexpr std::size_t cluster_block_bytes(int terms, int rows) {
  const auto t = static_cast<std::size_t>(terms), r = static_cast<std::size_t>(rows);
  return 16 * (rows == 1 ? t : t * 3 * ((r + 3) / 4));
}

// The uniform-block size `prt compress --max-clusters-per-draw` plans for: GL_MAX_UNIFORM_BLOCK_SIZE
// of Mesa, NVIDIA's and AMD's desktop drivers (GL 3.3 itself guarantees only 16,384). A driver
// with less regroups at load (render/gl/scene.h supercluster_note).
inline constexpr std::size_t kPlannedUniformBlockBytes = 65536;

}  // namespace prt::gl

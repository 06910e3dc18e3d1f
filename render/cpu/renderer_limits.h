// The GL renderer's limits, without GL: what the planners (host/pipeline) and the command line
// check a file against before it reaches render/gl.
#pragma once

#include "render/cpu/lobe.h"

namespace prt::gl {

inline constexpr int kMaxExitOrder = 8;     // 64 rows
inline constexpr int kMaxRendererPca = 16;  // four vec4 weight attributes
// The highest SH order the shaders evaluate: exit files up to kMaxExitOrder, incident files up
// to their light order, at most render::kMaxIncidentOrder.
inline constexpr int kMaxShaderOrder =
    kMaxExitOrder > render::kMaxIncidentOrder ? kMaxExitOrder : render::kMaxIncidentOrder;

}  // namespace prt::gl

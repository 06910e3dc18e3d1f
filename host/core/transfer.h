// The transfer vocabulary shared by the bake, the file formats, compression and the renderer:
// the kind of per-vertex transfer, and the scene's up axis.
#pragma once

#include <cstdint>
#include <string>

namespace prt {

enum class TransferKind : std::uint32_t {
  Diffuse = 0,   // transfer vectors: rows = 1, cols = N_l; radiance = t . l
  Exit = 1,      // exiting-radiance matrices M_p: rows = N_r, cols = N_l
  Incident = 2,  // transferred-incident matrices R_p T_p: rows = cols = N_l
};
const char* to_string(TransferKind kind);
// "diffuse", "exit", "incident"; InputError(name, ...) for anything else.
TransferKind parse_transfer_kind(const std::string& name);

// The scene's up axis ('x', 'y' or 'z'): the axis onto which the renderer and `prt reference`
// turn the environment's +z (host/lighting/environment.h up_rotation). The transfer itself
// does not depend on it (it is in world coordinates); the files record it so that every
// command measures and shows a bake under the same lighting.
bool valid_up_axis(char up);

}  // namespace prt

// Mesh files written atomically: the bytes of host/mesh/mesh_io.h encode_mesh, through
// host/io/atomic_file.h, so a failed write (a full disk, a signal) leaves the old file in place
// and no partial one.
#pragma once

#include <string>

#include "host/mesh/mesh.h"

namespace prt {

// Writes `mesh` to `path` in the format of its extension (encode_mesh). Throws InputError(path,
// problem) for an unknown extension, a failed write, or a target AtomicFile refuses.
void save_mesh(const std::string& path, const Mesh& mesh);

}  // namespace prt

// The glTF 2.0 export of a compressed transfer file (`prt export --gltf OUT.glb FILE.cpca`): one
// binary glTF (.glb) holding the mesh (POSITION, NORMAL, TANGENT, indices), the per-vertex CPCA
// data as custom attributes (_CLUSTER, _PCA_WEIGHTS_0.., _BITANGENT) and the cluster means and PCA
// vectors as two accessors named by the mesh's extras.prt_cpca, so that an engine can reproduce
// the renderer's shader. The layout is documented in docs/file-formats.md ("glTF export").
#pragma once

#include <string>

#include "host/io/cpca_file.h"

namespace prt {

// The version of the extras.prt_cpca layout this build writes (its "layout_version").
inline constexpr int kGltfCpcaLayoutVersion = 1;

// The name of the custom attribute holding the g-th group of four PCA weights.
std::string gltf_weight_attribute(int group);

// The .glb bytes of `file` (a file read_cpca accepted). InputError(subject, ...) for a file
// with no vertex or no triangle (a glTF accessor holds at least one element); InternalError for
// sizes that disagree with the header.
std::string encode_cpca_gltf(const CpcaFile& file, const std::string& subject);

// Writes encode_cpca_gltf(file, path) to `path` atomically (host/io/atomic_file.h): nothing is
// left at `path` on failure. InputError(path, ...) for I/O failures.
void export_cpca_gltf(const CpcaFile& file, const std::string& path);

}  // namespace prt

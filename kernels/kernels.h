// Access to the OpenCL C sources embedded at build time (see kernels/embed_kernels.cmake).
#pragma once
#include <string>

namespace prt::kernels {
// Returns the full source of kernels/<name> (for example "sh_eval.cl") with prt_shared.h
// inlined. Throws std::out_of_range for an unknown name.
const std::string& source(const std::string& name);
}  // namespace prt::kernels

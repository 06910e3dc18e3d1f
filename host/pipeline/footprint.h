// Before a long bake or compression starts: the output's size and an estimate of the peak
// resident memory, checked against what the machine has (host/io/system_resources.h), so that a
// job that cannot fit is refused with the figures instead of failing (or swapping) hours in.
//
// The bake's peak (host/bake/bake.h, memory) is modelled as
//   fixed + mesh + working + arrays x transfer,
// with the mesh as the file stores it (48 V + 12 T bytes), the working set per vertex (the ray
// origins' error bounds; glossy bounces the frames' rotations too) and per triangle (Embree's
// hierarchy), and arrays the transfer arrays held at once: written to the file at the
// end, 1 without bounces, 2 with one or two, 3 with more; streamed to it (bake_to_file), 0
// without bounces, 1 with one, 2 with two, 3 with more (at least 4/3 when the file has three
// channels and holds them: the one-channel direct term beside the array it is spread into).
// The compression reads the .prtb's transfer, then its mesh after CPCA; its peak is the larger
// of CPCA's (the transfer, the score lists and the model) and the writing's
// (the transfer, the mesh, the model and the per-vertex errors).
// The constants are fitted to peaks measured on this project's benchmarks (docs/scale.md
// prints estimate and measurement side by side); the estimate is meant to be within 25%.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "host/bake/bake.h"
#include "host/cpca/cpca.h"

namespace prt {

struct Footprint {
  std::uint64_t output_bytes = 0;  // the file written
  std::uint64_t peak_bytes = 0;    // estimated peak resident memory of the whole command
};

// Resident memory of the command before it holds any data: the process, its libraries, the
// OpenCL runtime and compiled kernels (measured: a 2,562-vertex bake peaks at 101 MiB, a
// compression of it at 56 MiB).
inline constexpr std::uint64_t kBakeFixedBytes = std::uint64_t{104} << 20;
inline constexpr std::uint64_t kCompressFixedBytes = std::uint64_t{60} << 20;
// Working bytes per vertex (the ray origins' error bounds, one float) and per triangle
// (Embree's hierarchy at its build's peak, which reads the mesh's positions and triangles in
// place) of the bake; the frames are made a batch at a time.
inline constexpr std::uint64_t kBakeBytesPerVertex = 4;
inline constexpr std::uint64_t kBakeBytesPerTriangle = 72;
// Per vertex added by bounces on matrices (every frame's rotation, 36, for the gather).
inline constexpr std::uint64_t kGlossyBounceBytesPerVertex = 36;

// The .prtb's size and the bake's peak for `mesh` baked with `options` (validated by the
// caller), its transfer `streamed` to the file (bake_to_file when bake_streams) or held whole.
// A subsurface material counts three channels; a per-vertex albedo with bounces one more
// transfer array (the bounces' albedo-scaled source) and its 12 bytes per vertex.
Footprint bake_footprint(const Mesh& mesh, const BakeOptions& options, bool streamed);

// The .cpca's size and the compression's peak for a .prtb holding `header` (its vertices,
// channels, rows and columns), compressed with `options` into a file that also keeps the
// uncompressed transfer when `keep_uncompressed`. prt compress never holds the .prtb whole: its
// transfer is read first, its mesh after CPCA.
Footprint compress_footprint(const BakeHeader& header, const cpca::Options& options,
                             bool keep_uncompressed);

// Throws InputError when the footprint does not fit: InputError(output, ...) when the output
// exceeds `disk` (the free space where it goes), InputError::value(memory_option, ...) when the
// peak exceeds `memory`. The message gives both figures in MiB or GiB and where `memory` came
// from (`memory_source`, e.g. "MemAvailable" or "--memory-limit"). An unknown figure (nullopt)
// is not checked.
void check_footprint(const Footprint& footprint, const std::string& what,
                     const std::string& output, std::optional<std::uint64_t> disk,
                     std::optional<std::uint64_t> memory, const std::string& memory_option,
                     const std::string& memory_source);

// "1.5 GiB", "230 MiB", "512 bytes": one decimal below 10 units, none above.
std::string byte_size_text(std::uint64_t bytes);

}  // namespace prt

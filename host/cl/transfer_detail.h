// Internal to the transfer kernels' sources: transfer_kernels.cpp (the device driver),
// transfer_twins.cpp (the CPU twins) and transfer_rotation.cpp (rotate_sh's tables and twin).
// The argument checks a kernel and its twin share (std::invalid_argument naming the problem, as
// host/cl/transfer_kernels.h states per function), and the fixed rotation tables the device
// uploads and the twin reads.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "host/cl/transfer_kernels.h"

namespace prt::transfer_detail {

std::size_t round_up(std::size_t n, std::size_t m);  // n rounded up to a multiple of m
int ceil_div(int a, int b);                          // ceil(a / b) for a >= 0, b > 0

// Rows of `width` floats copied into rows of `padded_width` (>= width), the rest zero: the device
// tables (y to cols_pad columns, z to rows_pad entries per sample). Zero padding makes the padded
// outputs zero; they are never read back.
std::vector<float> padded(const std::vector<float>& a, int samples, int width, int padded_width);

void check_tables(const ProjectionTables& t);
void check_rotate_args(int order, int count);
void check_rotations(const float* rotations, std::size_t vertices);
void check_gather_args(int samples, int width);
void check_hits(const RayHit* hits, std::size_t vertices, int samples, std::size_t triangle_count);
void check_triangles(const std::uint32_t* triangles, std::size_t triangle_count,
                     std::size_t vertex_count);
void check_glossy_source(const GlossySource& s, const ProjectionTables& t);
void check_glossy_batch(const GlossySource& s, std::size_t first, std::size_t vertices);

// X+ = D(Rx(+90 degrees)) and X- = D(Rx(-90 degrees)) for bands 0..PRT_MAX_SH_ORDER-1,
// row-compressed (kernels/prt_shared.h, PRT_ROT_*), values in double and rounded to float. An
// order n uses the rows below n^2. Built once per process (thread-safe static).
struct XTables {
  std::vector<cl_int> index;
  std::vector<double> value_d;
  std::vector<float> value;
};
const XTables& x_tables();

}  // namespace prt::transfer_detail

// rotate_sh's fixed band tables and its CPU twin (host/cl/transfer_kernels.h rotate_sh_twin,
// rotate_sh_euler_double; the device side is kernels/transfer.cl rotate_sh).
#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <vector>

#include "host/cl/transfer_detail.h"
#include "host/cl/transfer_kernels.h"
#include "host/core/sh.h"
#include "host/core/sh_rotation.h"
#include "kernels/prt_shared.h"

#include "host/cl/twin_rounding.h"

namespace prt {
namespace transfer_detail {
namespace {

// Entries of X+- below this are rounding residue of entries that vanish by symmetry, and are
// dropped: prt::sh::Rotation leaves at most 5.6e-16 there, while the smallest true entry over
// 32 bands is 2^-30 = 9.3e-10 (both measured; the gap is 6 orders wide). Dropping a residue
// changes a result by < 1e-15 |c|, far below float rounding.
constexpr double kZeroResidue = 1e-13;

}  // namespace

const XTables& x_tables() {
  static const XTables tables = [] {
    Eigen::Matrix3d rx;  // Rx(+90): y -> z, z -> -y
    rx << 1, 0, 0, 0, 0, -1, 0, 1, 0;
    const sh::Rotation rotations[2] = {sh::Rotation(PRT_MAX_SH_ORDER, rx),
                                       sh::Rotation(PRT_MAX_SH_ORDER, rx.transpose())};
    const int firsts[2] = {PRT_ROT_PLUS_FIRST, PRT_ROT_MINUS_FIRST};
    XTables t;
    t.index.assign(PRT_ROT_COLUMNS, 0);
    std::vector<cl_int> columns;
    for (int x = 0; x < 2; ++x) {
      for (int l = 0; l < PRT_MAX_SH_ORDER; ++l) {
        const Eigen::MatrixXd& band = rotations[x].band(l);
        for (int i = 0; i < 2 * l + 1; ++i) {
          t.index[static_cast<std::size_t>(firsts[x] + l * l + i)] =
              static_cast<cl_int>(columns.size());
          for (int j = 0; j < 2 * l + 1; ++j) {
            if (std::abs(band(i, j)) < kZeroResidue) continue;
            columns.push_back(j);
            t.value_d.push_back(band(i, j));
          }
        }
      }
      t.index[static_cast<std::size_t>(firsts[x] + PRT_ROT_ROWS)] =
          static_cast<cl_int>(columns.size());
    }
    t.index.insert(t.index.end(), columns.begin(), columns.end());
    t.value.assign(t.value_d.begin(), t.value_d.end());
    return t;
  }();
  return tables;
}

}  // namespace transfer_detail

using namespace transfer_detail;

namespace {

// The float algorithm of kernels/transfer.cl rotate_sh, operation for operation, as templates:
// T = float is the twin, T = double the exposed rotate_sh_euler_double (the same steps without
// float rounding, for the tests). See transfer.cl for the method and its references.

// Shepperd's quaternion (w, x, y, z) of a row-major rotation (prt_shared.h PRT_QUATERNION_OF).
template <class T>
void quaternion_of(const T r[9], T q[4]) {
  PRT_QUATERNION_OF(T, r, q);
}

// e^{ia}, e^{ib}, e^{ic} of R = Rz(a) Ry(b) Rz(c) (transfer.cl, rotate_sh's prologue).
template <class T>
struct EulerFactors {
  T a_re, a_im, b_re, b_im, c_re, c_im;
};

template <class T>
EulerFactors<T> euler_factors(const T r[9]) {
  T q[4];
  quaternion_of(r, q);
  T f[6];
  PRT_EULER_FACTORS(T, q, f);
  EulerFactors<T> e;
  e.a_re = f[0];
  e.a_im = f[1];
  e.b_re = f[2];
  e.b_im = f[3];
  e.c_re = f[4];
  e.c_im = f[5];
  return e;
}

// cos(m t), sin(m t) for m = 0..order-1 and t = a, b, c, as the powers e^{imt} =
// e^{i(m-1)t} e^{it} (prt_shared.h PRT_MULTIPLE_ANGLES).
template <class T>
struct MultipleAngles {
  T cos[3][PRT_MAX_SH_ORDER];  // [0]: a, [1]: b, [2]: c
  T sin[3][PRT_MAX_SH_ORDER];
};

template <class T>
void powers(int order, T e_re, T e_im, T* c, T* s) {
  PRT_MULTIPLE_ANGLES(T, order, e_re, e_im, c, s);
}

template <class T>
MultipleAngles<T> multiple_angles(int order, const EulerFactors<T>& e) {
  MultipleAngles<T> t;
  powers(order, e.a_re, e.a_im, t.cos[0], t.sin[0]);
  powers(order, e.b_re, e.b_im, t.cos[1], t.sin[1]);
  powers(order, e.c_re, e.c_im, t.cos[2], t.sin[2]);
  return t;
}

// Turns each (m, -m) pair of band l by m t (prt_shared.h PRT_ROTATE_Z).
template <class T>
void rotate_z(T* b, int l, const T* c, const T* s) {
  PRT_ROTATE_Z(T, b, l, c, s);
}

// out = X in for band l (prt_shared.h PRT_BAND_MULTIPLY): first = X's row starts, column and value
// its entries.
template <class T>
void band_multiply(const cl_int* first, const cl_int* column, const T* value, int l, const T* in,
                   T* out) {
  PRT_BAND_MULTIPLY(T, first, column, value, l, in, out);
}

// One vector of order^2 coefficients rotated in place (transfer.cl rotate_sh's band loop).
template <class T>
void rotate_vector(int order, const MultipleAngles<T>& t, const cl_int* x_index, const T* x_value,
                   T* coeffs) {
  const cl_int* plus = x_index + PRT_ROT_PLUS_FIRST;
  const cl_int* minus = x_index + PRT_ROT_MINUS_FIRST;
  const cl_int* column = x_index + PRT_ROT_COLUMNS;
  T band[2 * PRT_MAX_SH_ORDER - 1];
  T tmp[2 * PRT_MAX_SH_ORDER - 1];
  for (int l = 1; l < order; ++l) {
    const int size = 2 * l + 1;
    T* bl = coeffs + l * l;
    std::copy_n(bl, size, band);
    rotate_z(band, l, t.cos[2], t.sin[2]);
    band_multiply(plus, column, x_value, l, band, tmp);
    rotate_z(tmp, l, t.cos[1], t.sin[1]);
    band_multiply(minus, column, x_value, l, tmp, band);
    rotate_z(band, l, t.cos[0], t.sin[0]);
    std::copy_n(band, size, bl);
  }
}

}  // namespace

void rotate_sh_twin(int order, const float* rotations, std::size_t vertices, int count,
                    float* data) {
  check_rotate_args(order, count);
  check_rotations(rotations, vertices);
  if (count == 0) return;
  const XTables& x = x_tables();
  const std::size_t n2 = static_cast<std::size_t>(PRT_SH_NUM_COEFFS(order));
  for (std::size_t v = 0; v < vertices; ++v) {
    const MultipleAngles<float> angles = multiple_angles(order, euler_factors(rotations + 9 * v));
    for (int t = 0; t < count; ++t) {
      rotate_vector(
          order, angles, x.index.data(), x.value.data(),
          data + (v * static_cast<std::size_t>(count) + static_cast<std::size_t>(t)) * n2);
    }
  }
}

void rotate_sh_euler_double(int order, const double* rotation, double* data) {
  check_rotate_args(order, 1);
  const XTables& x = x_tables();
  rotate_vector(order, multiple_angles(order, euler_factors(rotation)), x.index.data(),
                x.value_d.data(), data);
}

}  // namespace prt

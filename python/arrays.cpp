// Arrays in and out of the Python module: every array argument is checked here (dtype, shape,
// contiguity) and refused with an exception naming the argument, never read out of bounds.
#include <cmath>
#include <string>

#include "python/module.h"

namespace prt::python {

py::array checked_matrix(py::handle obj, const char* name, char kind, py::ssize_t cols) {
  const std::string n(name);
  py::array a = py::array::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw py::type_error(n + ": expected a NumPy array (or a nested sequence of numbers), got " +
                         std::string(py::str(py::type::of(obj).attr("__name__"))));
  }
  const char k = a.dtype().kind();
  const bool ok_dtype =
      kind == 'f' ? (k == 'f' && (a.itemsize() == 4 || a.itemsize() == 8)) : (k == 'i' || k == 'u');
  if (!ok_dtype)
    throw py::type_error(n + ": dtype " + std::string(py::str(a.dtype())) + " is not accepted (" +
                         (kind == 'f' ? "float32 or float64" : "an integer dtype") + ")");
  if (a.ndim() != 2 || a.shape(1) != cols)
    throw py::value_error(n + ": expected shape (N, " + std::to_string(cols) + "), got " +
                          std::string(py::str(py::tuple(py::cast(
                              std::vector<py::ssize_t>(a.shape(), a.shape() + a.ndim()))))));
  if (!(a.flags() & py::array::c_style))
    throw py::value_error(n + ": the array is not C-contiguous (pass numpy.ascontiguousarray(" + n +
                          "))");
  return a;
}

std::vector<double> as_doubles(const py::array& a) {
  std::vector<double> out(static_cast<std::size_t>(a.size()));
  if (a.itemsize() == 4) {
    const float* p = static_cast<const float*>(a.data());
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = double{p[i]};
  } else {
    const double* p = static_cast<const double*>(a.data());
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = p[i];
  }
  return out;
}

std::vector<std::int64_t> as_int64(const py::array& a, const char* name) {
  std::vector<std::int64_t> out(static_cast<std::size_t>(a.size()));
  const bool is_signed = a.dtype().kind() == 'i';
  const auto* bytes = static_cast<const unsigned char*>(a.data());
  for (std::size_t i = 0; i < out.size(); ++i) {
    const unsigned char* e = bytes + i * static_cast<std::size_t>(a.itemsize());
    switch (a.itemsize()) {
      case 1: out[i] = is_signed ? *reinterpret_cast<const std::int8_t*>(e) : *e; break;
      case 2:
        out[i] = is_signed ? *reinterpret_cast<const std::int16_t*>(e)
                           : *reinterpret_cast<const std::uint16_t*>(e);
        break;
      case 4:
        out[i] = is_signed ? *reinterpret_cast<const std::int32_t*>(e)
                           : *reinterpret_cast<const std::uint32_t*>(e);
        break;
      case 8: {
        if (is_signed) {
          out[i] = *reinterpret_cast<const std::int64_t*>(e);
        } else {
          const std::uint64_t u = *reinterpret_cast<const std::uint64_t*>(e);
          // Beyond int64: out of range of any mesh, kept out of range (-1 is refused too).
          out[i] = u > static_cast<std::uint64_t>(INT64_MAX) ? -1 : static_cast<std::int64_t>(u);
        }
        break;
      }
      default:
        throw py::type_error(std::string(name) + ": integer dtype of " +
                             std::to_string(a.itemsize()) + " bytes is not accepted");
    }
  }
  return out;
}

Eigen::Vector3d vector3(py::handle obj, const char* name, bool finite) {
  py::array a = py::array::ensure(obj);
  if (!a) PyErr_Clear();
  if (!a || a.size() != 3 ||
      (a.dtype().kind() != 'f' && a.dtype().kind() != 'i' && a.dtype().kind() != 'u'))
    throw py::value_error(std::string(name) + ": expected 3 numbers");
  py::array_t<double, py::array::c_style | py::array::forcecast> d(a);
  Eigen::Vector3d v(d.data()[0], d.data()[1], d.data()[2]);
  if (finite && !v.allFinite())
    throw py::value_error(std::string(name) + ": the 3 numbers must be finite");
  return v;
}

}  // namespace prt::python

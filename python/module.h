// The pieces of the Python module `prt` (docs/python.md), one file per concept: arrays in and out
// (arrays.cpp), meshes, bakes and .prtb files, CPCA and .cpca files, lighting and radiance.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "host/core/error.h"
#include "host/io/bake_file.h"
#include "host/io/cpca_file.h"
#include "host/mesh/mesh.h"
#include "host/pipeline/bake_auto.h"

namespace prt::python {

namespace py = pybind11;

// ---- Arrays (arrays.cpp) ----

// A NumPy view of `count` elements of `data` with `shape`, kept alive by `owner` (the Python
// object that holds the C++ storage): no copy. Writable only when `writable`.
template <class T>
py::array view(const T* data, std::vector<py::ssize_t> shape, py::handle owner,
               bool writable = false) {
  py::array a(py::dtype::of<T>(), std::move(shape), {}, data, owner);
  if (!writable)
    py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

// A new NumPy array that owns `values` (moved into a capsule): no copy.
template <class T>
py::array owned(std::vector<T>&& values, std::vector<py::ssize_t> shape) {
  auto* heap = new std::vector<T>(std::move(values));
  py::capsule free_it(heap, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array(py::dtype::of<T>(), std::move(shape), {}, heap->data(), free_it);
}

// `obj` as a C-contiguous NumPy array of 2 dimensions with `cols` columns (rows free), checked:
// TypeError "<name>: ..." unless it is (or converts to) an array of a dtype accepted by `kind`
// ('f': float32 or float64, 'i': any integer type), ValueError "<name>: ..." for another number
// of dimensions or columns, or an array that is not C-contiguous. No copy.
py::array checked_matrix(py::handle obj, const char* name, char kind, py::ssize_t cols);

// The elements of a checked_matrix as doubles / 64-bit integers (one explicit conversion).
std::vector<double> as_doubles(const py::array& a);
std::vector<std::int64_t> as_int64(const py::array& a, const char* name);

// A 3-vector argument (a sequence or array of 3 numbers, finite when `finite`), else ValueError
// naming it.
Eigen::Vector3d vector3(py::handle obj, const char* name, bool finite = true);

// ---- Errors (module.cpp) ----

// The Python keyword of an InputError's subject: InputError::value's options field as the
// binding spells it, a command-line flag ("--clusters") as its keyword ("clusters"); empty for
// a file or another subject.
std::string keyword_of(const InputError& e);

// f(), with an InputError about a flag or a name turned into one about the keyword `name`.
template <class F>
auto as_keyword(const char* name, F f) {
  try {
    return f();
  } catch (const InputError& e) {
    if (e.is_value()) throw;
    throw InputError::value(name, e.problem());
  }
}

// ---- The wrapped objects ----

struct PyMesh {
  Mesh mesh;
  std::vector<std::string> warnings;  // the validation's warnings (repairs made)
};

struct PyBake {
  BakeFile file;
  std::vector<pipeline::AutoChoice> choices;  // auto=True: each choice and its reason
};

struct PyCpca {
  CpcaFile file;
};

void register_mesh(py::module_& m);
void register_bake(py::module_& m);
void register_cpca(py::module_& m);
void register_lighting(py::module_& m);

// Arrays of a mesh (positions, triangles, frames) as views owned by `owner`.
py::array positions_view(const Mesh& mesh, py::handle owner);
py::array triangles_view(const Mesh& mesh, py::handle owner);
py::object frame_view(const std::vector<Eigen::Vector3f>& v, py::handle owner);

}  // namespace prt::python

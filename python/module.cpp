// The Python module `prt` (docs/python.md): meshes, the bake, CPCA, .prtb and .cpca files,
// environment maps and radiance, over NumPy arrays. Errors: prt.InputError (a ValueError) for bad
// input, with the C++ message and `keyword` naming the argument; prt.DeviceError (a
// RuntimeError) for OpenCL failures; RuntimeError for internal errors.
#include <algorithm>
#include <string>

#include "host/cl/cl_runtime.h"
#include "host/core/error.h"
#include "python/module.h"

namespace prt::python {

std::string keyword_of(const InputError& e) {
  std::string s = e.subject();
  if (e.is_value()) {
    // Options fields spelled otherwise by the binding.
    if (s == "light_order") return "order";
    return s;
  }
  if (s.rfind("--", 0) != 0) return "";
  s = s.substr(2);
  std::replace(s.begin(), s.end(), '-', '_');
  if (s == "auto") return "auto";
  return s;
}

namespace {

// The message of an InputError as Python shows it: "keyword: problem" for a named argument
// (InputError::value or a command-line flag), else what() (a file's path and the problem).
std::string message_of(const InputError& e, const std::string& keyword) {
  return keyword.empty() ? std::string(e.what()) : keyword + ": " + e.problem();
}

}  // namespace

}  // namespace prt::python

PYBIND11_MODULE(prt, m) {
  using namespace prt::python;
  m.doc() =
      "prt: precomputed radiance transfer with clustered PCA (Sloan et al. 2003): meshes, the "
      "bake, CPCA compression, .prtb / .cpca files, environment maps and radiance on NumPy "
      "arrays (docs/python.md).";
  static py::exception<prt::InputError> input_error(m, "InputError", PyExc_ValueError);
  input_error.doc() =
      "Bad input (a value, an array, a file); a ValueError. `keyword` names the argument "
      "(None for a file, whose path starts the message).";
  input_error.attr("keyword") = py::none();
  static py::exception<prt::cl::ClError> device_error(m, "DeviceError", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const prt::InputError& e) {
      const std::string keyword = keyword_of(e);
      py::object value = py::handle(input_error.ptr())(py::str(message_of(e, keyword)));
      value.attr("keyword") = keyword.empty() ? py::object(py::none()) : py::str(keyword);
      PyErr_SetObject(input_error.ptr(), value.ptr());
    } catch (const prt::cl::ClError& e) {
      device_error(e.what());
    } catch (const prt::InternalError& e) {
      PyErr_SetString(PyExc_RuntimeError, (std::string("prt internal error: ") + e.what()).c_str());
    }
  });
  register_mesh(m);
  register_bake(m);
  register_cpca(m);
  register_lighting(m);
}

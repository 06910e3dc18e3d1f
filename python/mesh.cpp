// prt.Mesh, prt.load_mesh: meshes from files and from NumPy arrays, validated as files are
// (host/mesh/mesh_validate.h).
#include <string>

#include "host/core/error.h"
#include "host/mesh/mesh_io.h"
#include "host/mesh/mesh_validate.h"
#include "python/module.h"

namespace prt::python {

static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float), "positions must be packed floats");

py::array positions_view(const Mesh& mesh, py::handle owner) {
  return view(mesh.positions.empty() ? nullptr : mesh.positions.front().data(),
              {static_cast<py::ssize_t>(mesh.positions.size()), 3}, owner);
}

py::array triangles_view(const Mesh& mesh, py::handle owner) {
  return view(mesh.triangle_indices(), {static_cast<py::ssize_t>(mesh.triangles.size()), 3}, owner);
}

py::object frame_view(const std::vector<Eigen::Vector3f>& v, py::handle owner) {
  if (v.empty()) return py::none();
  return view(v.front().data(), {static_cast<py::ssize_t>(v.size()), 3}, owner);
}

namespace {

std::vector<std::string> warnings_of(const ValidationReport& report) {
  std::vector<std::string> out;
  for (const ValidationIssue& i : report.issues)
    if (i.severity == Severity::Warning) out.push_back(i.code + ": " + i.message);
  return out;
}

// The argument a fatal validation issue is about.
std::string argument_of(const ValidationReport& report) {
  if (report.has("non-finite-coordinate") || report.has("too-large") || report.vertices == 0)
    return "vertices";
  return "faces";
}

// A mesh from vertices (N x 3 float32 or float64) and faces (M x 3 integers), through the same
// validation and repairs as a file (build_mesh): InputError::value("vertices" or "faces", ...)
// for a fatal problem (empty, NaN or infinite, out-of-range indices, no valid face).
PyMesh mesh_from_arrays(py::handle vertices, py::handle faces) {
  const py::array v = checked_matrix(vertices, "vertices", 'f', 3);
  const py::array f = checked_matrix(faces, "faces", 'i', 3);
  PolygonSoup soup;
  const std::vector<double> xyz = as_doubles(v);
  soup.positions.resize(xyz.size() / 3);
  for (std::size_t i = 0; i < soup.positions.size(); ++i)
    soup.positions[i] = Eigen::Vector3d(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]).cast<float>();
  const std::vector<std::int64_t> idx = as_int64(f, "faces");
  soup.faces.resize(idx.size() / 3);
  for (std::size_t i = 0; i < soup.faces.size(); ++i)
    soup.faces[i] = {idx[3 * i], idx[3 * i + 1], idx[3 * i + 2]};
  const ValidationReport report = validate(soup);
  if (report.has_fatal()) throw InputError::value(argument_of(report), report.fatal_message());
  PyMesh out;
  out.mesh = build_mesh(soup);
  out.warnings = warnings_of(report);
  return out;
}

PyMesh load(const std::string& path) {
  LoadedMesh loaded = load_mesh(path);
  return PyMesh{std::move(loaded.mesh), warnings_of(loaded.report)};
}

}  // namespace

void register_mesh(py::module_& m) {
  py::class_<PyMesh>(m, "Mesh",
                     "A validated triangle mesh: vertices (V x 3 float32), faces (T x 3 uint32, "
                     "counter-clockwise seen from outside), read-only views without copies.")
      .def(py::init(&mesh_from_arrays), py::arg("vertices"), py::arg("faces"),
           "From arrays: vertices N x 3 (float32 or float64, C-contiguous; float64 is rounded to "
           "float32), faces M x 3 (any integer dtype, C-contiguous), validated and repaired as a "
           "mesh file is (degenerate faces and unused vertices dropped: see `warnings`). Raises "
           "prt.InputError (keyword 'vertices' or 'faces') for empty arrays, NaN or infinite "
           "coordinates, out-of-range indices or no valid face; TypeError for a wrong dtype, "
           "ValueError for a wrong shape or a non-contiguous array.")
      .def_property_readonly(
          "vertices",
          [](py::object self) { return positions_view(self.cast<PyMesh&>().mesh, self); })
      .def_property_readonly(
          "faces", [](py::object self) { return triangles_view(self.cast<PyMesh&>().mesh, self); })
      .def_readonly("warnings", &PyMesh::warnings,
                    "The validation's warnings ('code: message'), the repairs it made")
      .def("__repr__", [](const PyMesh& p) {
        return "<prt.Mesh " + std::to_string(p.mesh.positions.size()) + " vertices, " +
               std::to_string(p.mesh.triangles.size()) + " triangles>";
      });
  m.def("load_mesh", &load, py::arg("path"),
        "Reads a mesh file (.obj, .ply, .off, .stl) with the command line's validation; "
        "prt.InputError naming the file for anything it refuses.");
}

}  // namespace prt::python

// prt.compress, prt.Cpca, prt.read_cpca, prt.write_cpca: clustered PCA of a bake
// (host/cpca/cpca.h, as `prt compress` runs it) and .cpca files.
#include <string>

#include "host/cpca/cpca.h"
#include "host/io/cpca_file.h"
#include "python/module.h"

namespace prt::python {
namespace {

// `prt compress` without coherence or superclusters: compress_bake, then make_cpca_file.
PyCpca compress(const PyBake& bake, std::size_t clusters, int pca, const std::string& method,
                std::uint64_t seed, bool keep_uncompressed, unsigned threads) {
  cpca::Options co;
  co.clusters = clusters;
  co.pca = pca;
  co.method = as_keyword("method", [&] { return cpca::parse_method(method); });
  if (co.method == cpca::Method::Vq) co.pca = 0;
  co.seed = seed;
  co.threads = threads;
  cpca::validate_options(co);
  if (bake.file.header.vertices == 0)
    throw InputError::value("bake", "the bake has no vertices to compress");
  py::gil_scoped_release release;
  cpca::Stats stats;
  const cpca::Model model = compress_bake(bake.file, co, &stats);
  return PyCpca{make_cpca_file(bake.file, model, stats, co, keep_uncompressed)};
}

py::ssize_t ss(std::size_t n) { return static_cast<py::ssize_t>(n); }

}  // namespace

void register_cpca(py::module_& m) {
  py::class_<PyCpca>(m, "Cpca",
                     "A CPCA model of a bake (.cpca): header fields and read-only views of the "
                     "model (cluster_ids, weights, means, basis, pca_counts, vertex_error).")
      .def_property_readonly("kind", [](const PyCpca& c) { return to_string(c.file.header.kind); })
      .def_property_readonly("vertices", [](const PyCpca& c) { return c.file.header.vertices; })
      .def_property_readonly("channels", [](const PyCpca& c) { return c.file.header.channels; })
      .def_property_readonly("order", [](const PyCpca& c) { return c.file.header.light_order; })
      .def_property_readonly("exit_order", [](const PyCpca& c) { return c.file.header.exit_order; })
      .def_property_readonly("up", [](const PyCpca& c) { return std::string(1, c.file.header.up); })
      .def_property_readonly("clusters", [](const PyCpca& c) { return c.file.model.clusters; })
      .def_property_readonly("max_pca", [](const PyCpca& c) { return c.file.model.max_pca; })
      .def_property_readonly("method",
                             [](const PyCpca& c) { return cpca::to_string(c.file.header.method); })
      .def_property_readonly("squared_error",
                             [](const PyCpca& c) { return c.file.header.squared_error; })
      .def_property_readonly(
          "relative_error", [](const PyCpca& c) { return c.file.header.relative_error; },
          "squared error / |data|^2")
      .def_property_readonly("has_reference",
                             [](const PyCpca& c) { return c.file.header.has_reference; })
      .def_property_readonly("cluster_ids",
                             [](py::object self) {
                               const cpca::Model& mo = self.cast<PyCpca&>().file.model;
                               return view(mo.assignment.data(), {ss(mo.points)}, self);
                             })
      .def_property_readonly(
          "weights",
          [](py::object self) {
            const cpca::Model& mo = self.cast<PyCpca&>().file.model;
            return view(mo.weights.data(), {ss(mo.points), ss(mo.max_pca)}, self);
          })
      .def_property_readonly("means",
                             [](py::object self) {
                               const cpca::Model& mo = self.cast<PyCpca&>().file.model;
                               return view(mo.means.data(), {ss(mo.clusters), ss(mo.dims)}, self);
                             })
      .def_property_readonly(
          "basis",
          [](py::object self) {
            const cpca::Model& mo = self.cast<PyCpca&>().file.model;
            return view(mo.basis.data(), {ss(mo.clusters), ss(mo.max_pca), ss(mo.dims)}, self);
          })
      .def_property_readonly("pca_counts",
                             [](py::object self) {
                               const cpca::Model& mo = self.cast<PyCpca&>().file.model;
                               return view(mo.pca_count.data(), {ss(mo.clusters)}, self);
                             })
      .def_property_readonly("vertex_error",
                             [](py::object self) {
                               const CpcaFile& f = self.cast<PyCpca&>().file;
                               return view(f.vertex_error.data(), {ss(f.vertex_error.size())},
                                           self);
                             })
      .def_property_readonly(
          "positions",
          [](py::object self) { return positions_view(self.cast<PyCpca&>().file.mesh, self); })
      .def_property_readonly(
          "faces",
          [](py::object self) { return triangles_view(self.cast<PyCpca&>().file.mesh, self); })
      .def(
          "write", [](const PyCpca& c, const std::string& path) { write_cpca(path, c.file); },
          py::arg("path"), "Writes the .cpca file atomically (host/io/cpca_file.h).",
          py::call_guard<py::gil_scoped_release>())
      .def("__repr__", [](const PyCpca& c) {
        return "<prt.Cpca " + std::string(to_string(c.file.header.kind)) + ", " +
               std::to_string(c.file.model.clusters) + " clusters, n' " +
               std::to_string(c.file.model.max_pca) + ">";
      });
  m.def(
      "read_cpca", [](const std::string& path) { return PyCpca{read_cpca(path)}; }, py::arg("path"),
      "Reads and verifies a .cpca file; prt.InputError naming the file.",
      py::call_guard<py::gil_scoped_release>());
  m.def(
      "write_cpca", [](const PyCpca& c, const std::string& path) { write_cpca(path, c.file); },
      py::arg("cpca"), py::arg("path"), "Writes a .cpca file atomically.",
      py::call_guard<py::gil_scoped_release>());
  m.def("compress", &compress, py::arg("bake"), py::kw_only(), py::arg("clusters") = 64,
        py::arg("pca") = 8, py::arg("method") = "iterative", py::arg("seed") = 1,
        py::arg("keep_uncompressed") = false, py::arg("threads") = 0,
        "Clustered PCA of a prt.Bake as `prt compress` makes it (defaults alike: 64 clusters, "
        "8 PCA vectors, method 'iterative' | 'static' | 'vq'); returns a prt.Cpca. The GIL is "
        "released meanwhile.");
}

}  // namespace prt::python

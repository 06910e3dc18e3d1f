// prt.project_environment and prt.radiance: SH lighting from an environment map
// (host/lighting/environment.h) and per-vertex radiance of a bake or of its CPCA reconstruction
// (host/pipeline/measure.h prt_radiance, the formula `prt reference` measures).

#include <optional>
#include <string>

#include "host/core/parallel.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"
#include "host/cpca/cpca.h"
#include "host/lighting/environment.h"
#include "host/pipeline/measure.h"
#include "python/module.h"

namespace prt::python {
namespace {

// N_l x 3 float32 (row j: coefficient j of red, green, blue) from channel-major lighting.
py::array coefficients_of(const lighting::Lighting& l) {
  const std::size_t n = static_cast<std::size_t>(sh::num_coeffs(l.order));
  std::vector<float> rows(3 * n);
  for (std::size_t j = 0; j < n; ++j)
    for (std::size_t c = 0; c < 3; ++c) rows[3 * j + c] = l.rgb[c * n + j];
  return owned(std::move(rows), {static_cast<py::ssize_t>(n), 3});
}

// An N_l x 3 lighting argument for a file of light order `order`: ValueError unless its rows
// are exactly order^2 (and TypeError, ValueError from checked_matrix), prt.InputError for a
// non-finite coefficient.
lighting::Lighting lighting_of(py::handle obj, std::uint32_t order) {
  const py::array a = checked_matrix(obj, "lighting", 'f', 3);
  const std::size_t n = static_cast<std::size_t>(order) * order;
  if (static_cast<std::size_t>(a.shape(0)) != n)
    throw py::value_error("lighting: expected " + std::to_string(n) + " x 3 coefficients (order " +
                          std::to_string(order) + ", the file's light order), got " +
                          std::to_string(a.shape(0)) + " rows");
  const std::vector<double> v = as_doubles(a);
  lighting::Lighting l;
  l.order = static_cast<int>(order);
  l.rgb.resize(3 * n);
  for (std::size_t j = 0; j < n; ++j)
    for (std::size_t c = 0; c < 3; ++c) {
      if (!std::isfinite(v[3 * j + c]))
        throw InputError::value("lighting", "coefficient " + std::to_string(j) + " is not finite");
      l.rgb[c * n + j] = static_cast<float>(v[3 * j + c]);
    }
  return l;
}

struct Source {
  BakeHeader header;  // what one point means (kind, channels, orders)
  const Mesh* mesh = nullptr;
  const float* transfer = nullptr;  // V x D, or null: the CPCA reconstruction of `model`
  const cpca::Model* model = nullptr;
};

// Radiance of every vertex (V x 3 float32) towards world direction `view` (exit files; diffuse
// ones ignore it), prt_radiance per vertex, in parallel, without the GIL.
py::array radiance_of(const Source& s, py::handle lighting_obj, py::handle view_obj) {
  if (s.header.kind == TransferKind::Incident)
    throw InputError::value("kind",
                            "radiance from incident files needs a run-time lobe "
                            "(prt render); only diffuse and exit files are supported");
  const lighting::Lighting l = lighting_of(lighting_obj, s.header.light_order);
  Eigen::Vector3d w(0, 0, 1);
  if (s.header.kind == TransferKind::Exit) {
    if (view_obj.is_none())
      throw InputError::value("view",
                              "exit matrices need a view direction (world, towards the "
                              "viewer)");
    w = vector3(view_obj, "view");
    if (w.norm() == 0) throw InputError::value("view", "must not be the zero vector");
    w.normalize();
  }
  const std::size_t V = s.mesh->positions.size();
  const std::size_t dims = cpca_point_dims(s.header);
  std::vector<float> rgb(3 * V);
  {
    py::gil_scoped_release release;
    parallel_for(V, [&](std::size_t p, unsigned) {
      std::vector<float> x;
      const float* t = s.transfer ? s.transfer + p * dims : nullptr;
      if (!t) {
        x.resize(dims);
        cpca::reconstruct(*s.model, p, x.data());
        t = x.data();
      }
      const Eigen::Vector3d r =
          pipeline::prt_radiance(s.header, *s.mesh, static_cast<std::uint32_t>(p), t, w, l);
      for (int c = 0; c < 3; ++c) rgb[3 * p + c] = static_cast<float>(r[c]);
    });
  }
  return owned(std::move(rgb), {static_cast<py::ssize_t>(V), 3});
}

py::array bake_radiance(const PyBake& b, py::handle lighting_obj, py::handle view) {
  return radiance_of(Source{b.file.header, &b.file.mesh, b.file.transfer.data(), nullptr},
                     lighting_obj, view);
}

py::array cpca_radiance(const PyCpca& c, py::handle lighting_obj, py::handle view) {
  const CpcaHeader& h = c.file.header;
  BakeHeader bh;
  bh.kind = h.kind;
  bh.vertices = h.vertices;
  bh.channels = h.channels;
  bh.light_order = h.light_order;
  bh.exit_order = h.exit_order;
  return radiance_of(Source{bh, &c.file.mesh, nullptr, &c.file.model}, lighting_obj, view);
}

py::array project(const std::optional<std::string>& path, int order, const std::string& up,
                  const std::string& window) {
  const sh::Window w = as_keyword("window", [&] { return sh::parse_window(window, "window"); });
  if (up.size() != 1) throw InputError::value("up", "'" + up + "' is not one of x, y, z");
  lighting::Lighting l;
  {
    py::gil_scoped_release release;
    const lighting::Environment env =
        path ? lighting::load_environment(*path) : lighting::builtin_environment();
    l = as_keyword("order", [&] { return lighting::scene_lighting(env, order, up[0], w); });
  }
  return coefficients_of(l);
}

}  // namespace

void register_lighting(py::module_& m) {
  m.def("project_environment", &project, py::arg("path") = py::none(), py::kw_only(),
        py::arg("order") = 5, py::arg("up") = "z", py::arg("window") = "none",
        "SH lighting of an equirectangular map (EXR or .hdr; None: the built-in sky) at `order`, "
        "turned onto the scene's up axis and windowed as prt render does "
        "(lighting::scene_lighting): an order^2 x 3 float32 array (row j: coefficient j of red, "
        "green, blue), in the world frame.");
  m.def("radiance", &bake_radiance, py::arg("bake"), py::arg("lighting"),
        py::arg("view") = py::none(),
        "Per-vertex RGB radiance (V x 3 float32) of a prt.Bake under `lighting` (order^2 x 3, "
        "the bake's light order, world frame): diffuse t_c . l_c; exit y(F^T view) . (M_c l_c) "
        "for one world direction `view` towards the viewer. Incident files are refused.");
  m.def("radiance", &cpca_radiance, py::arg("cpca"), py::arg("lighting"),
        py::arg("view") = py::none(),
        "The same from a prt.Cpca's CPCA reconstruction of each vertex's transfer.");
}

}  // namespace prt::python

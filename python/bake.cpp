// prt.bake, prt.Bake, prt.read_bake, prt.write_bake: the bake of host/bake/bake.h (and the
// command line's --auto, host/pipeline/bake_auto.h) with a progress callback, and .prtb files.

#include <atomic>
#include <optional>
#include <string>

#include "host/bake/bake.h"
#include "host/core/brdf.h"
#include "host/core/error.h"
#include "host/core/sh_projection.h"
#include "host/lighting/environment.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_io.h"
#include "python/module.h"

namespace prt::python {
namespace {

// Thrown through the bake's workers when the progress callback raised: the bake stops, and the
// Python error (kept in ProgressRelay) is raised once the bake has returned.
struct CallbackRaised : std::exception {
  const char* what() const noexcept override { return "the progress callback raised"; }
};

// Calls a Python progress callback from the bake's worker threads (which the bake serialises):
// the GIL is taken for the call only; the first exception (KeyboardInterrupt included) is kept
// and stops the bake.
class ProgressRelay {
 public:
  explicit ProgressRelay(py::object callback) : callback_(std::move(callback)) {}
  ~ProgressRelay() {
    py::gil_scoped_acquire gil;
    error_.reset();
    callback_ = py::object();
  }
  void operator()(std::size_t done, std::size_t total, int pass, int passes) {
    if (raised_.load()) throw CallbackRaised();
    py::gil_scoped_acquire gil;
    try {
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
      callback_(done, total, pass, passes);
    } catch (py::error_already_set& e) {
      error_.emplace(std::move(e));
      raised_.store(true);
      throw CallbackRaised();
    }
  }
  // With the GIL held, after the bake: raises the callback's error.
  [[noreturn]] void rethrow() {
    py::error_already_set e = std::move(*error_);
    error_.reset();
    throw e;
  }

 private:
  py::object callback_;
  std::optional<py::error_already_set> error_;
  std::atomic<bool> raised_{false};
};

Eigen::Vector3f albedo_of(py::handle obj) {
  py::array scalar = py::array::ensure(obj);  // a number, a NumPy scalar or a 0-d array
  if (!scalar) PyErr_Clear();
  if (scalar && scalar.ndim() == 0 &&
      (scalar.dtype().kind() == 'f' || scalar.dtype().kind() == 'i' ||
       scalar.dtype().kind() == 'u')) {
    const float a = obj.cast<float>();
    return {a, a, a};
  }
  const Eigen::Vector3d v = vector3(obj, "albedo", false);  // validate_bake_options checks it
  return v.cast<float>();
}

const Mesh& mesh_argument(py::handle obj, std::optional<PyMesh>& loaded) {
  if (py::isinstance<PyMesh>(obj)) return obj.cast<PyMesh&>().mesh;
  if (py::isinstance<py::str>(obj) || py::hasattr(obj, "__fspath__")) {
    const py::object path = py::module_::import("os").attr("fspath")(obj);
    if (!py::isinstance<py::str>(path)) throw py::type_error("mesh: a path must be a str");
    LoadedMesh l = load_mesh(path.cast<std::string>());
    loaded.emplace(PyMesh{std::move(l.mesh), {}});
    return loaded->mesh;
  }
  throw py::type_error("mesh: expected a prt.Mesh or a mesh file's path");
}

struct BakeArgs {
  std::optional<std::string> kind;
  std::string material, projection, device, up, accumulate, window;
  py::object albedo;
  std::optional<int> order, exit_order, rays, bounces;
  std::optional<bool> shadows;
  std::uint64_t seed;
  double scale;
  bool automatic;
  std::optional<double> target_error;
  std::optional<std::string> env;
  bool uniform_rays;
};

// The command line's option checks (host/cli/cmd_bake.cpp BakeCommand::options), with the
// keywords' names.
BakeOptions bake_options(const BakeArgs& a) {
  if (a.automatic) {
    const std::pair<const char*, bool> chosen[] = {{"kind", a.kind.has_value()},
                                                   {"order", a.order.has_value()},
                                                   {"exit_order", a.exit_order.has_value()},
                                                   {"rays", a.rays.has_value()},
                                                   {"bounces", a.bounces.has_value()},
                                                   {"shadows", a.shadows.has_value()}};
    for (const auto& [name, given] : chosen)
      if (given)
        throw InputError::value("auto",
                                std::string("chooses ") + name + " itself: drop one of the two");
  } else {
    if (a.target_error || a.env)
      throw InputError::value("target_error", "target_error and env need auto=True");
    if (a.window != "none")
      throw InputError::value("window", "needs auto=True (the window is chosen at render time)");
    if (a.uniform_rays) throw InputError::value("uniform_rays", "needs auto=True");
  }
  BakeOptions bo;
  if (a.order) bo.order = *a.order;
  if (a.exit_order) bo.exit_order = *a.exit_order;
  if (a.rays) bo.rays = *a.rays;
  if (a.bounces) bo.bounces = *a.bounces;
  if (a.shadows) bo.shadows = *a.shadows;
  bo.seed = a.seed;
  bo.device = a.device;
  const bool subsurface = a.material.rfind("subsurface", 0) == 0;
  if (subsurface && !a.albedo.is_none())
    throw InputError::value("albedo",
                            "does not apply to a subsurface material: its colour "
                            "follows from its coefficients (docs/subsurface.md)");
  if (!subsurface && a.scale != 1.0)
    throw InputError::value("scale",
                            "converts subsurface presets (material='subsurface:PRESET') "
                            "and nothing else");
  const Eigen::Vector3f albedo = subsurface           ? Eigen::Vector3f::Ones()
                                 : a.albedo.is_none() ? Eigen::Vector3f::Constant(0.8f)
                                                      : albedo_of(a.albedo);
  bo.material = as_keyword("material", [&] { return parse_material(a.material, albedo, a.scale); });
  bo.kind = as_keyword("kind", [&] { return parse_transfer_kind(a.kind.value_or("diffuse")); });
  bo.projection = as_keyword("projection", [&] { return parse_projection(a.projection); });
  as_keyword("window", [&] { return sh::parse_window(a.window, "window"); });
  bo.accumulate = parse_accumulation(a.accumulate);
  if (a.up.size() != 1) throw InputError::value("up", "'" + a.up + "' is not one of x, y, z");
  bo.up = a.up[0];
  if (a.automatic)
    bo.kind =
        bo.material.kind == Material::Kind::Lambert ? TransferKind::Diffuse : TransferKind::Exit;
  validate_bake_options(bo);
  if (a.automatic && !(a.target_error.value_or(0.02) > 0 && a.target_error.value_or(0.02) < 1))
    throw InputError::value("target_error", "must be in (0, 1) (a relative RMS radiance error)");
  return bo;
}

// auto=True: the plan of `prt bake --auto` (host/cli/cmd_bake.cpp BakeCommand::plan), without
// the check against the reference afterwards.
BakeOptions auto_options(Mesh& mesh, BakeOptions bo, const BakeArgs& a,
                         std::vector<pipeline::AutoChoice>* choices) {
  const sh::Window window = sh::parse_window(a.window, "window");
  const lighting::Environment env =
      a.env ? lighting::load_environment(*a.env) : lighting::builtin_environment();
  pipeline::AutoPlan plan = pipeline::plan_auto_bake_material(
      mesh, bo, a.target_error.value_or(0.02), env, !a.uniform_rays, window);
  bo = plan.options;
  validate_bake_options(bo);
  *choices = std::move(plan.choices);
  return bo;
}

PyBake run_bake(py::handle mesh_obj, const BakeArgs& a, py::object progress) {
  BakeOptions bo = bake_options(a);  // before reading the mesh, as the command line
  std::optional<PyMesh> loaded;
  Mesh mesh = mesh_argument(mesh_obj, loaded);
  if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
    throw py::type_error("progress: expected a callable (done, total, pass, passes) or None");
  PyBake out;
  std::optional<ProgressRelay> relay;
  if (!progress.is_none()) relay.emplace(progress);
  bool raised = false;
  {
    py::gil_scoped_release release;
    if (!mesh.has_frames()) compute_frames(mesh);
    if (a.automatic) bo = auto_options(mesh, bo, a, &out.choices);
    BakeProgress callback;
    if (relay)
      callback = [&relay](std::size_t done, std::size_t total, int pass, int passes,
                          std::uint64_t) { (*relay)(done, total, pass, passes); };
    try {
      out.file = bake(mesh, bo, nullptr, callback);
    } catch (const CallbackRaised&) {
      raised = true;
    }
  }
  if (raised) relay->rethrow();
  return out;
}

}  // namespace

void register_bake(py::module_& m) {
  py::class_<PyBake>(m, "Bake",
                     "A bake (.prtb): the header's fields, the mesh with its frames, and "
                     "`transfer`, a read-only float32 view V x channels x rows x cols.")
      .def_property_readonly("kind", [](const PyBake& b) { return to_string(b.file.header.kind); })
      .def_property_readonly("vertices", [](const PyBake& b) { return b.file.header.vertices; })
      .def_property_readonly("triangles", [](const PyBake& b) { return b.file.header.triangles; })
      .def_property_readonly("channels", [](const PyBake& b) { return b.file.header.channels; })
      .def_property_readonly("order", [](const PyBake& b) { return b.file.header.light_order; })
      .def_property_readonly("exit_order", [](const PyBake& b) { return b.file.header.exit_order; })
      .def_property_readonly("rays", [](const PyBake& b) { return b.file.header.rays; })
      .def_property_readonly("bounces", [](const PyBake& b) { return b.file.header.bounces; })
      .def_property_readonly("shadows", [](const PyBake& b) { return b.file.header.shadows; })
      .def_property_readonly("up", [](const PyBake& b) { return std::string(1, b.file.header.up); })
      .def_property_readonly("seed", [](const PyBake& b) { return b.file.header.seed; })
      .def_property_readonly("material", [](const PyBake& b) { return b.file.header.material; })
      .def_property_readonly("projection", [](const PyBake& b) { return b.file.header.projection; })
      .def_property_readonly("options_json",
                             [](const PyBake& b) { return b.file.header.options_json; })
      .def_property_readonly(
          "auto_choices",
          [](const PyBake& b) {
            py::list out;
            for (const auto& c : b.choices) out.append(py::make_tuple(c.option, c.value, c.reason));
            return out;
          },
          "auto=True: (option, value, reason) of each choice; empty otherwise or when read")
      .def_property_readonly(
          "transfer",
          [](py::object self) {
            const BakeFile& f = self.cast<PyBake&>().file;
            const BakeHeader& h = f.header;
            return view(f.transfer.data(),
                        {static_cast<py::ssize_t>(h.vertices), static_cast<py::ssize_t>(h.channels),
                         static_cast<py::ssize_t>(h.rows()), static_cast<py::ssize_t>(h.cols())},
                        self);
          })
      .def_property_readonly(
          "positions",
          [](py::object self) { return positions_view(self.cast<PyBake&>().file.mesh, self); })
      .def_property_readonly(
          "faces",
          [](py::object self) { return triangles_view(self.cast<PyBake&>().file.mesh, self); })
      .def_property_readonly(
          "normals",
          [](py::object self) { return frame_view(self.cast<PyBake&>().file.mesh.normals, self); })
      .def_property_readonly(
          "tangents",
          [](py::object self) { return frame_view(self.cast<PyBake&>().file.mesh.tangents, self); })
      .def_property_readonly("bitangents",
                             [](py::object self) {
                               return frame_view(self.cast<PyBake&>().file.mesh.bitangents, self);
                             })
      .def(
          "write", [](const PyBake& b, const std::string& path) { write_bake(path, b.file); },
          py::arg("path"), "Writes the .prtb file atomically (host/io/bake_file.h).",
          py::call_guard<py::gil_scoped_release>())
      .def("__repr__", [](const PyBake& b) {
        const BakeHeader& h = b.file.header;
        return "<prt.Bake " + std::string(to_string(h.kind)) + ", " + std::to_string(h.vertices) +
               " vertices, order " + std::to_string(h.light_order) + ">";
      });
  m.def(
      "read_bake",
      [](const std::string& path) {
        return PyBake{read_bake(path), {}};
      },
      py::arg("path"), "Reads and verifies a .prtb file; prt.InputError naming the file.",
      py::call_guard<py::gil_scoped_release>());
  m.def(
      "write_bake", [](const PyBake& b, const std::string& path) { write_bake(path, b.file); },
      py::arg("bake"), py::arg("path"), "Writes a .prtb file atomically.",
      py::call_guard<py::gil_scoped_release>());
  m.def(
      "bake",
      [](py::handle mesh, std::optional<std::string> kind, std::string material, py::object albedo,
         std::optional<int> order, std::optional<int> exit_order, std::optional<int> rays,
         std::optional<int> bounces, std::optional<bool> shadows, std::uint64_t seed,
         std::string device, std::string projection, std::string up, std::string accumulate,
         double scale, bool automatic, std::optional<double> target_error,
         std::optional<std::string> env, bool uniform_rays, std::string window,
         py::object progress) {
        const BakeArgs a{kind,   material,  projection,   device, up,          accumulate, window,
                         albedo, order,     exit_order,   rays,   bounces,     shadows,    seed,
                         scale,  automatic, target_error, env,    uniform_rays};
        return run_bake(mesh, a, progress);
      },
      py::arg("mesh"), py::kw_only(), py::arg("kind") = py::none(), py::arg("material") = "lambert",
      py::arg("albedo") = py::none(), py::arg("order") = py::none(),
      py::arg("exit_order") = py::none(), py::arg("rays") = py::none(),
      py::arg("bounces") = py::none(), py::arg("shadows") = py::none(), py::arg("seed") = 1,
      py::arg("device") = "", py::arg("projection") = "ls", py::arg("up") = "z",
      py::arg("accumulate") = "float", py::arg("scale") = 1.0, py::arg("auto") = false,
      py::arg("target_error") = py::none(), py::arg("env") = py::none(),
      py::arg("uniform_rays") = false, py::arg("window") = "none", py::arg("progress") = py::none(),
      "Bakes a mesh (a prt.Mesh or a file path) as `prt bake` does, with the same defaults: "
      "kind 'diffuse' | 'exit' | 'incident', material (the CLI's --material spec), albedo "
      "(a number or R,G,B; default 0.8), order 5, exit_order 0 (= order), rays 256, bounces 0, "
      "shadows True, seed 1, device (the --device spec; '' picks the first GPU, else the first "
      "device). auto=True plans kind, orders, rays, bounces and shadows for target_error "
      "(default 0.02) under env (a map's path; default the built-in sky), as --auto does "
      "(without its check against the reference). progress(done, total, pass, passes) is "
      "called with the GIL after each batch; an exception in it stops the bake and is raised. "
      "Returns a prt.Bake.");
}

}  // namespace prt::python

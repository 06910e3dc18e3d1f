// prt env info MAP: load an HDR environment (EXR or .hdr) and project it onto SH.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>

#include "host/cli/commands.h"
#include "host/cli/option_checks.h"
#include "host/core/error.h"
#include "host/io/image_io.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"
#include "host/lighting/environment.h"

namespace prt::cli {

void register_env(CLI::App& app) {
  auto* env = app.add_subcommand("env", "Environment maps");
  env->require_subcommand(1);
  {
    auto* resample = env->add_subcommand(
        "resample", "Shrink an equirectangular map by an integer factor (solid-angle-weighted "
                    "box filter) into an EXR");
    struct Opts {
      std::string path, out;
      int width = 256;
    };
    auto o = std::make_shared<Opts>();
    resample->add_option("MAP", o->path, "Equirectangular map (.exr, .hdr)")->required();
    resample->add_option("-o,--output", o->out, "Output EXR (written atomically)")->required();
    resample->add_option("--width", o->width, "Width of the result (divides the map's width)")
        ->capture_default_str();
    resample->callback([o] {
      check_output("--output", o->out, {".exr"}, {o->path});
      const Image map = lighting::load_environment(o->path).map;
      if (o->width < 1 || map.width % o->width != 0)
        throw InputError("--width", std::to_string(o->width) + " does not divide the map's width " +
                                        std::to_string(map.width));
      const Image small = lighting::downsample_equirect(map, map.width / o->width);
      write_exr(o->out, small);
      std::printf("%s: %d x %d -> %s: %d x %d\n", o->path.c_str(), map.width, map.height,
                  o->out.c_str(), small.width, small.height);
    });
  }
  auto* info = env->add_subcommand(
      "info", "Load an equirectangular EXR or .hdr map and print its SH projection");
  struct Opts {
    std::string path;
    int order = 5;
    std::string window = "none";
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  info->add_option("MAP", o->path, "Equirectangular map (.exr, any compression; .hdr)")->required();
  info->add_option("--order", o->order, "SH order (bands 0..order-1)")
      ->check(CLI::Range(1, sh::kMaxOrder))
      ->capture_default_str();
  info->add_option("--window", o->window, "Ringing window: none, hanning, lanczos")
      ->check(CLI::IsMember({"none", "hanning", "lanczos"}))
      ->capture_default_str();
  info->add_flag("--json", o->json, "Print JSON (coefficients as order^2 x 3)");
  info->callback([o] {
    const auto t0 = std::chrono::steady_clock::now();
    const Image map = lighting::load_environment(o->path).map;  // the one validation of maps
    const auto t1 = std::chrono::steady_clock::now();
    Eigen::MatrixX3d c = sh::project_equirect(o->order, map);
    const std::map<std::string, sh::Window> windows = {{"none", sh::Window::None},
                                                       {"hanning", sh::Window::Hanning},
                                                       {"lanczos", sh::Window::Lanczos}};
    for (int ch = 0; ch < 3; ++ch) {
      std::vector<double> col(c.rows());
      for (Eigen::Index i = 0; i < c.rows(); ++i) col[i] = c(i, ch);
      sh::apply_window(o->order, windows.at(o->window), col.data());
      for (Eigen::Index i = 0; i < c.rows(); ++i) c(i, ch) = col[i];
    }
    const auto t2 = std::chrono::steady_clock::now();
    // Mean radiance = c_0 / (2 sqrt(pi)) since y_0 = 1 / (2 sqrt(pi)).
    const double y0 = 0.5 / std::sqrt(std::numbers::pi);
    std::vector<double> band_energy(o->order, 0.0);
    for (Eigen::Index i = 0; i < c.rows(); ++i)
      band_energy[sh::band_of(static_cast<int>(i))] += c.row(i).squaredNorm();
    const double load_s = std::chrono::duration<double>(t1 - t0).count();
    const double proj_s = std::chrono::duration<double>(t2 - t1).count();
    if (o->json) {
      nlohmann::json coeffs = nlohmann::json::array();
      for (Eigen::Index i = 0; i < c.rows(); ++i) coeffs.push_back({c(i, 0), c(i, 1), c(i, 2)});
      print_json({{"file", o->path},
                  {"width", map.width},
                  {"height", map.height},
                  {"order", o->order},
                  {"window", o->window},
                  {"mean_radiance", {c(0, 0) * y0, c(0, 1) * y0, c(0, 2) * y0}},
                  {"band_energy", band_energy},
                  {"coefficients", coeffs},
                  {"load_seconds", load_s},
                  {"projection_seconds", proj_s}});
      return;
    }
    std::printf("%s: %d x %d, loaded in %.3f s, projected to order %d in %.3f s (window %s)\n",
                o->path.c_str(), map.width, map.height, load_s, o->order, proj_s,
                o->window.c_str());
    std::printf("mean radiance (R, G, B): %.5g %.5g %.5g\n", c(0, 0) * y0, c(0, 1) * y0,
                c(0, 2) * y0);
    std::printf("%5s %14s %10s\n", "band", "energy (RGB)", "fraction");
    double total = 0;
    for (double e : band_energy) total += e;
    for (int l = 0; l < o->order; ++l)
      std::printf("%5d %14.6g %10.4f\n", l, band_energy[l], total > 0 ? band_energy[l] / total : 0);
  });
}

}  // namespace prt::cli

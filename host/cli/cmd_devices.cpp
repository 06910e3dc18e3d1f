// prt devices [--json]: every OpenCL platform and device.
#include <cstdio>

#include "host/cl/cl_runtime.h"
#include "host/cli/commands.h"

namespace prt::cli {

nlohmann::json device_json(const cl::DeviceInfo& d) {
  return {{"platform_index", d.platform_index},
          {"device_index", d.device_index},
          {"platform", d.platform},
          {"name", d.name},
          {"vendor", d.vendor},
          {"version", d.version},
          {"driver", d.driver},
          {"type", d.type},
          {"compute_units", d.compute_units},
          {"global_memory_bytes", d.global_memory},
          {"local_memory_bytes", d.local_memory},
          {"max_alloc_bytes", d.max_alloc},
          {"fp64", d.fp64}};
}

void register_devices(CLI::App& app) {
  auto* cmd = app.add_subcommand("devices", "List every OpenCL platform and device");
  auto json = std::make_shared<bool>(false);
  cmd->add_flag("--json", *json, "Print a JSON array instead of a table");
  cmd->callback([json] {
    const auto devices = cl::list_devices();
    if (*json) {
      nlohmann::json out = nlohmann::json::array();
      for (std::size_t i = 0; i < devices.size(); ++i) {
        auto j = device_json(devices[i]);
        j["index"] = i;
        out.push_back(j);
      }
      print_json(out);
      return;
    }
    if (devices.empty()) {
      std::printf("no OpenCL device found (install an ICD, e.g. pocl-opencl-icd)\n");
      return;
    }
    std::printf("%-3s %-5s %-12s %5s %10s %5s  %s\n", "#", "P:D", "type", "CUs", "memory", "fp64",
                "name (platform)");
    for (std::size_t i = 0; i < devices.size(); ++i) {
      const auto& d = devices[i];
      std::printf("%-3zu %d:%-3d %-12s %5u %7.1f GiB %5s  %s (%s)\n", i, d.platform_index,
                  d.device_index, d.type.c_str(), d.compute_units,
                  static_cast<double>(d.global_memory) / (1024.0 * 1024.0 * 1024.0),
                  d.fp64 ? "yes" : "no", d.name.c_str(), d.platform.c_str());
    }
  });
}

}  // namespace prt::cli

// OpenCL runtime: device listing and selection, checked API calls, program builds.
//
// Error tiers (host/core/error.h): a device specification that matches nothing is bad user input
// (prt::InputError naming "--device"); a failing OpenCL call is a ClError that names the call and
// the error code, and for a failed program build carries the device's full build log.
//
// Every OpenCL call in the project goes through this layer: either a raw call checked with
// check(), or OpenCL C++ bindings (opencl.hpp, built with CL_HPP_ENABLE_EXCEPTIONS) inside
// checked(), which turns the bindings' cl::Error into ClError.
//
// Note on names: this namespace is prt::cl, so code inside namespace prt (or prt::cl) must spell
// the Khronos bindings ::cl::Buffer, ::cl::Kernel, ...; plain cl::Buffer would find prt::cl.
#pragma once

#include <CL/opencl.hpp>

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace prt::cl {

// One OpenCL device as the ICD loader reports it. Plain data: copyable, no OpenCL handles.
struct DeviceInfo {
  int platform_index = 0;           // position of the platform in clGetPlatformIDs
  int device_index = 0;             // position of the device in its platform (CL_DEVICE_TYPE_ALL)
  std::string platform;             // CL_PLATFORM_NAME
  std::string name;                 // CL_DEVICE_NAME
  std::string vendor;               // CL_DEVICE_VENDOR
  std::string version;              // CL_DEVICE_VERSION, "OpenCL <major>.<minor> <vendor text>"
  std::string driver;               // CL_DRIVER_VERSION
  std::string type;                 // "gpu", "cpu", "accelerator", "custom" or "other"
  unsigned compute_units = 0;       // CL_DEVICE_MAX_COMPUTE_UNITS
  std::uint64_t global_memory = 0;  // CL_DEVICE_GLOBAL_MEM_SIZE, bytes
  std::uint64_t local_memory = 0;   // CL_DEVICE_LOCAL_MEM_SIZE, bytes
  std::uint64_t max_alloc = 0;      // CL_DEVICE_MAX_MEM_ALLOC_SIZE, bytes (largest one buffer)
  bool fp64 = false;                // CL_DEVICE_DOUBLE_FP_CONFIG != 0
  bool fp32_correctly_rounded_divide_sqrt = false;  // CL_DEVICE_SINGLE_FP_CONFIG bit
};

// Every device of every platform, platforms in loader order, devices in platform order.
// Empty when no platform is installed (the ICD loader's CL_PLATFORM_NOT_FOUND_KHR, -1001, or
// zero platforms) and for platforms that report no device; other failures throw ClError.
std::vector<DeviceInfo> list_devices();

// One line describing a device for listings and error messages, for example
//   "0 (0:0) pthread-skylake-avx512 [cpu] Portable Computing Language, OpenCL 3.0 PoCL ..."
// where the first number is its position in list_devices() (the "N" of select_devices).
std::string describe(const DeviceInfo& info, int list_position);

// Resolves a --device specification against list_devices(). spec is a comma-separated list of
// entries (surrounding blanks ignored, letters compared case-insensitively):
//   "" or "default"   the first GPU if there is one, else the first device;
//   "N"               the N-th device of list_devices() (0-based);
//   "P:D"             device D of platform P;
//   "cpu", "gpu", "accelerator", "custom"   every device of that type (at least one);
//   "all"             every device;
//   anything else     every device whose name contains it.
// The result keeps the order of the entries, each device at most once. Throws
// prt::InputError::value("device", ...) when an entry matches nothing, an entry is empty, or no device
// exists at all; the message lists the available devices.
std::vector<DeviceInfo> select_devices(const std::string& spec);

// Name of an OpenCL error code, for example "CL_OUT_OF_RESOURCES" for -5: every code of cl.h
// (OpenCL 1.0 to 3.0) and of the Khronos extension headers; "CL_SUCCESS" for 0;
// "unknown OpenCL error" otherwise. The returned string is static.
const char* error_name(cl_int code);

// A failed OpenCL call. what() is "<call> failed: <NAME> (<code>)", followed by ": <detail>"
// when there is one (for a failed build, the device, the options and the full build log).
class ClError : public std::runtime_error {
 public:
  ClError(const std::string& call, cl_int code, const std::string& detail = "");
  const std::string& call() const { return call_; }
  cl_int code() const { return code_; }
  const std::string& detail() const { return detail_; }

 private:
  std::string call_;
  cl_int code_;
  std::string detail_;
};

// Throws ClError(call, code) unless code is CL_SUCCESS. For raw C API calls.
void check(cl_int code, const char* call);

// Runs f() and returns its result; a ::cl::Error thrown by the bindings becomes a ClError whose
// call is the bindings' own call name (cl::Error::what(), e.g. "clCreateBuffer") and whose
// detail is `context` (what this project was doing, e.g. "sh_eval output buffer, 4096 bytes").
template <class F>
decltype(auto) checked(const std::string& context, F&& f) {
  try {
    return f();
  } catch (const ::cl::Error& e) {
    throw ClError(e.what(), e.err(), context);
  }
}

// One device with its own context and in-order command queue, and a cache of built programs.
// Not thread-safe: use one Device per host thread (several Devices may share a physical device).
// Movable, not copyable (the program cache belongs to one context).
class Device {
 public:
  // Opens the device that `info` (from list_devices or select_devices) describes. Throws
  // prt::InputError::value("device", ...) when that platform/device position no longer exists or
  // holds a differently named device, and ClError when the context or queue cannot be created.
  explicit Device(const DeviceInfo& info);
  Device(Device&&) noexcept = default;
  Device& operator=(Device&&) noexcept = default;
  Device(const Device&) = delete;
  Device& operator=(const Device&) = delete;

  const DeviceInfo& info() const { return info_; }
  ::cl::Context& context() { return context_; }
  ::cl::CommandQueue& queue() { return queue_; }
  ::cl::Device& device() { return device_; }

  // Builds kernels/<kernel_file> (the source embedded at build time, prt::kernels::source) for
  // this device with the given compiler options. Programs are cached per (file, options): a
  // second call returns the same program without compiling. Throws ClError("clBuildProgram", ...)
  // whose message holds the device's full build log when compilation fails, and
  // std::out_of_range for a file that was not embedded.
  ::cl::Program build(const std::string& kernel_file, const std::string& options = "");

  // Builds OpenCL C `source` (not cached). `name` labels it in errors and in the build log's
  // locations (a `#line 1 "<name>"` is prepended). Same errors as build(). Meant for tests and
  // for generated sources.
  ::cl::Program build_source(const std::string& name, const std::string& source,
                             const std::string& options = "");

 private:
  DeviceInfo info_;
  ::cl::Device device_;
  ::cl::Context context_;
  ::cl::CommandQueue queue_;
  std::map<std::pair<std::string, std::string>, ::cl::Program> programs_;
};

}  // namespace prt::cl

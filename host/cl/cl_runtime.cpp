#include "host/cl/cl_runtime.h"

#include <algorithm>
#include <cctype>
#include <sstream>

#include "host/core/error.h"
#include "kernels/kernels.h"

namespace prt::cl {
namespace {

// The ICD loader's "no platform installed" code (cl_ext.h, cl_khr_icd). Spelled as a number
// because CL_TARGET_OPENCL_VERSION=120 builds may not see the extension macro.
constexpr cl_int kPlatformNotFoundKhr = -1001;

// Some drivers include the terminating NUL (and padding blanks) in string queries.
std::string clean(std::string s) {
  while (!s.empty() && (s.back() == '\0' || std::isspace(static_cast<unsigned char>(s.back()))))
    s.pop_back();
  std::size_t start = 0;
  while (start < s.size() && std::isspace(static_cast<unsigned char>(s[start]))) ++start;
  return s.substr(start);
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string type_name(cl_device_type type) {
  // A device may set several bits (CL_DEVICE_TYPE_DEFAULT with its real type); the real type wins.
  if (type & CL_DEVICE_TYPE_GPU) return "gpu";
  if (type & CL_DEVICE_TYPE_CPU) return "cpu";
  if (type & CL_DEVICE_TYPE_ACCELERATOR) return "accelerator";
  if (type & CL_DEVICE_TYPE_CUSTOM) return "custom";
  return "other";
}

std::vector<::cl::Platform> platforms() {
  std::vector<::cl::Platform> result;
  cl_uint count = 0;
  const cl_int err = clGetPlatformIDs(0, nullptr, &count);
  if (err == kPlatformNotFoundKhr || (err == CL_SUCCESS && count == 0)) return result;
  check(err, "clGetPlatformIDs");
  std::vector<cl_platform_id> ids(count);
  check(clGetPlatformIDs(count, ids.data(), nullptr), "clGetPlatformIDs");
  // retainObject = false: platform ids are not reference counted.
  for (cl_platform_id id : ids) result.emplace_back(id, false);
  return result;
}

// Devices of one platform; a platform with none reports CL_DEVICE_NOT_FOUND, which is not an
// error for listing.
std::vector<::cl::Device> devices_of(const ::cl::Platform& platform) {
  std::vector<::cl::Device> devices;
  cl_uint count = 0;
  const cl_int err = clGetDeviceIDs(platform(), CL_DEVICE_TYPE_ALL, 0, nullptr, &count);
  if (err == CL_DEVICE_NOT_FOUND || (err == CL_SUCCESS && count == 0)) return devices;
  check(err, "clGetDeviceIDs");
  std::vector<cl_device_id> ids(count);
  check(clGetDeviceIDs(platform(), CL_DEVICE_TYPE_ALL, count, ids.data(), nullptr),
        "clGetDeviceIDs");
  // Root devices need no retain (clRetainDevice is a no-op for them); the wrapper's release is
  // likewise a no-op.
  for (cl_device_id id : ids) devices.emplace_back(id, false);
  return devices;
}

DeviceInfo query(const ::cl::Platform& platform, const ::cl::Device& device, int p, int d) {
  return checked("querying OpenCL device " + std::to_string(p) + ":" + std::to_string(d), [&] {
    DeviceInfo info;
    info.platform_index = p;
    info.device_index = d;
    info.platform = clean(platform.getInfo<CL_PLATFORM_NAME>());
    info.name = clean(device.getInfo<CL_DEVICE_NAME>());
    info.vendor = clean(device.getInfo<CL_DEVICE_VENDOR>());
    info.version = clean(device.getInfo<CL_DEVICE_VERSION>());
    info.driver = clean(device.getInfo<CL_DRIVER_VERSION>());
    info.type = type_name(device.getInfo<CL_DEVICE_TYPE>());
    info.compute_units = device.getInfo<CL_DEVICE_MAX_COMPUTE_UNITS>();
    info.global_memory = device.getInfo<CL_DEVICE_GLOBAL_MEM_SIZE>();
    info.local_memory = device.getInfo<CL_DEVICE_LOCAL_MEM_SIZE>();
    info.max_alloc = device.getInfo<CL_DEVICE_MAX_MEM_ALLOC_SIZE>();
    info.fp64 = device.getInfo<CL_DEVICE_DOUBLE_FP_CONFIG>() != 0;
    info.fp32_correctly_rounded_divide_sqrt =
        (device.getInfo<CL_DEVICE_SINGLE_FP_CONFIG>() & CL_FP_CORRECTLY_ROUNDED_DIVIDE_SQRT) != 0;
    return info;
  });
}

std::string available(const std::vector<DeviceInfo>& all) {
  std::string text = "available devices:";
  for (std::size_t i = 0; i < all.size(); ++i)
    text += "\n  " + describe(all[i], static_cast<int>(i));
  return text;
}

bool all_digits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return std::isdigit(static_cast<unsigned char>(c));
  });
}

// Parses a decimal position; -1 when it does not fit an int (then it matches nothing).
int position(const std::string& digits) {
  if (digits.size() > 9) return -1;  // 9 digits always fit a 32-bit int
  return std::stoi(digits);
}

}  // namespace

std::vector<DeviceInfo> list_devices() {
  std::vector<DeviceInfo> result;
  const std::vector<::cl::Platform> all = platforms();
  for (std::size_t p = 0; p < all.size(); ++p) {
    const std::vector<::cl::Device> devices = devices_of(all[p]);
    for (std::size_t d = 0; d < devices.size(); ++d)
      result.push_back(query(all[p], devices[d], static_cast<int>(p), static_cast<int>(d)));
  }
  return result;
}

std::string describe(const DeviceInfo& info, int list_position) {
  std::ostringstream out;
  out << list_position << " (" << info.platform_index << ":" << info.device_index << ") "
      << info.name << " [" << info.type << "] " << info.platform << ", " << info.version << ", "
      << info.compute_units << " compute units, " << (info.global_memory >> 20) << " MiB";
  return out.str();
}

std::vector<DeviceInfo> select_devices(const std::string& spec) {
  const std::vector<DeviceInfo> all = list_devices();
  if (all.empty())
    throw InputError::value(
        "device",
        "no OpenCL device found (no OpenCL platform is installed; install an ICD "
        "such as PoCL, package pocl-opencl-icd)");

  std::vector<std::size_t> chosen;
  auto add = [&](std::size_t i) {
    if (std::find(chosen.begin(), chosen.end(), i) == chosen.end()) chosen.push_back(i);
  };
  auto fail = [&](const std::string& problem) {
    throw InputError::value("device", problem + "; " + available(all));
  };

  std::vector<std::string> entries;
  {
    std::string entry;
    std::istringstream in(spec);
    while (std::getline(in, entry, ',')) entries.push_back(clean(entry));
    if (entries.empty()) entries.push_back("");                      // spec "" means "default"
    if (!spec.empty() && spec.back() == ',') entries.push_back("");  // getline drops it
  }
  const bool single = entries.size() == 1;

  for (const std::string& raw : entries) {
    const std::string entry = lower(raw);
    if (entry.empty() && !single) fail("empty entry in device list '" + spec + "'");
    if (entry.empty() || entry == "default") {
      auto gpu =
          std::find_if(all.begin(), all.end(), [](const DeviceInfo& d) { return d.type == "gpu"; });
      add(gpu != all.end() ? static_cast<std::size_t>(gpu - all.begin()) : 0);
    } else if (entry == "all") {
      for (std::size_t i = 0; i < all.size(); ++i) add(i);
    } else if (all_digits(entry)) {
      const int n = position(entry);
      if (n < 0 || static_cast<std::size_t>(n) >= all.size())
        fail("no device number " + raw + " (there are " + std::to_string(all.size()) + ")");
      add(static_cast<std::size_t>(n));
    } else if (const std::size_t colon = entry.find(':'); colon != std::string::npos &&
                                                          all_digits(entry.substr(0, colon)) &&
                                                          all_digits(entry.substr(colon + 1))) {
      const int p = position(entry.substr(0, colon));
      const int d = position(entry.substr(colon + 1));
      auto it = std::find_if(all.begin(), all.end(), [&](const DeviceInfo& info) {
        return info.platform_index == p && info.device_index == d;
      });
      if (it == all.end()) fail("no device " + raw + " (platform:device)");
      add(static_cast<std::size_t>(it - all.begin()));
    } else if (entry == "cpu" || entry == "gpu" || entry == "accelerator" || entry == "custom") {
      bool any = false;
      for (std::size_t i = 0; i < all.size(); ++i)
        if (all[i].type == entry) {
          add(i);
          any = true;
        }
      if (!any) fail("no " + entry + " device");
    } else {
      bool any = false;
      for (std::size_t i = 0; i < all.size(); ++i)
        if (lower(all[i].name).find(entry) != std::string::npos) {
          add(i);
          any = true;
        }
      if (!any) fail("no device name contains '" + raw + "'");
    }
  }

  std::vector<DeviceInfo> result;
  for (std::size_t i : chosen) result.push_back(all[i]);
  return result;
}

const char* error_name(cl_int code) {
  // Numbers, not macros: with CL_TARGET_OPENCL_VERSION=120 cl.h hides the 2.x/3.0 codes, and the
  // extension codes live in headers this file does not need. Values from the Khronos headers
  // (cl.h, cl_ext.h, cl_gl.h, cl_egl.h, cl_d3d10.h, cl_d3d11.h, cl_dx9_media_sharing.h).
  switch (code) {
    case 0: return "CL_SUCCESS";
    case -1: return "CL_DEVICE_NOT_FOUND";
    case -2: return "CL_DEVICE_NOT_AVAILABLE";
    case -3: return "CL_COMPILER_NOT_AVAILABLE";
    case -4: return "CL_MEM_OBJECT_ALLOCATION_FAILURE";
    case -5: return "CL_OUT_OF_RESOURCES";
    case -6: return "CL_OUT_OF_HOST_MEMORY";
    case -7: return "CL_PROFILING_INFO_NOT_AVAILABLE";
    case -8: return "CL_MEM_COPY_OVERLAP";
    case -9: return "CL_IMAGE_FORMAT_MISMATCH";
    case -10: return "CL_IMAGE_FORMAT_NOT_SUPPORTED";
    case -11: return "CL_BUILD_PROGRAM_FAILURE";
    case -12: return "CL_MAP_FAILURE";
    case -13: return "CL_MISALIGNED_SUB_BUFFER_OFFSET";               // 1.1
    case -14: return "CL_EXEC_STATUS_ERROR_FOR_EVENTS_IN_WAIT_LIST";  // 1.1
    case -15: return "CL_COMPILE_PROGRAM_FAILURE";                    // 1.2
    case -16: return "CL_LINKER_NOT_AVAILABLE";
    case -17: return "CL_LINK_PROGRAM_FAILURE";
    case -18: return "CL_DEVICE_PARTITION_FAILED";
    case -19: return "CL_KERNEL_ARG_INFO_NOT_AVAILABLE";
    case -30: return "CL_INVALID_VALUE";
    case -31: return "CL_INVALID_DEVICE_TYPE";
    case -32: return "CL_INVALID_PLATFORM";
    case -33: return "CL_INVALID_DEVICE";
    case -34: return "CL_INVALID_CONTEXT";
    case -35: return "CL_INVALID_QUEUE_PROPERTIES";
    case -36: return "CL_INVALID_COMMAND_QUEUE";
    case -37: return "CL_INVALID_HOST_PTR";
    case -38: return "CL_INVALID_MEM_OBJECT";
    case -39: return "CL_INVALID_IMAGE_FORMAT_DESCRIPTOR";
    case -40: return "CL_INVALID_IMAGE_SIZE";
    case -41: return "CL_INVALID_SAMPLER";
    case -42: return "CL_INVALID_BINARY";
    case -43: return "CL_INVALID_BUILD_OPTIONS";
    case -44: return "CL_INVALID_PROGRAM";
    case -45: return "CL_INVALID_PROGRAM_EXECUTABLE";
    case -46: return "CL_INVALID_KERNEL_NAME";
    case -47: return "CL_INVALID_KERNEL_DEFINITION";
    case -48: return "CL_INVALID_KERNEL";
    case -49: return "CL_INVALID_ARG_INDEX";
    case -50: return "CL_INVALID_ARG_VALUE";
    case -51: return "CL_INVALID_ARG_SIZE";
    case -52: return "CL_INVALID_KERNEL_ARGS";
    case -53: return "CL_INVALID_WORK_DIMENSION";
    case -54: return "CL_INVALID_WORK_GROUP_SIZE";
    case -55: return "CL_INVALID_WORK_ITEM_SIZE";
    case -56: return "CL_INVALID_GLOBAL_OFFSET";
    case -57: return "CL_INVALID_EVENT_WAIT_LIST";
    case -58: return "CL_INVALID_EVENT";
    case -59: return "CL_INVALID_OPERATION";
    case -60: return "CL_INVALID_GL_OBJECT";
    case -61: return "CL_INVALID_BUFFER_SIZE";
    case -62: return "CL_INVALID_MIP_LEVEL";
    case -63: return "CL_INVALID_GLOBAL_WORK_SIZE";  // 1.1
    case -64: return "CL_INVALID_PROPERTY";          // 1.1
    case -65: return "CL_INVALID_IMAGE_DESCRIPTOR";  // 1.2
    case -66: return "CL_INVALID_COMPILER_OPTIONS";
    case -67: return "CL_INVALID_LINKER_OPTIONS";
    case -68: return "CL_INVALID_DEVICE_PARTITION_COUNT";
    case -69: return "CL_INVALID_PIPE_SIZE";  // 2.0
    case -70: return "CL_INVALID_DEVICE_QUEUE";
    case -71: return "CL_INVALID_SPEC_ID";  // 2.2
    case -72: return "CL_MAX_SIZE_RESTRICTION_EXCEEDED";
    // Extensions.
    case -1000: return "CL_INVALID_GL_SHAREGROUP_REFERENCE_KHR";
    case -1001: return "CL_PLATFORM_NOT_FOUND_KHR";
    case -1002: return "CL_INVALID_D3D10_DEVICE_KHR";
    case -1003: return "CL_INVALID_D3D10_RESOURCE_KHR";
    case -1004: return "CL_D3D10_RESOURCE_ALREADY_ACQUIRED_KHR";
    case -1005: return "CL_D3D10_RESOURCE_NOT_ACQUIRED_KHR";
    case -1006: return "CL_INVALID_D3D11_DEVICE_KHR";
    case -1007: return "CL_INVALID_D3D11_RESOURCE_KHR";
    case -1008: return "CL_D3D11_RESOURCE_ALREADY_ACQUIRED_KHR";
    case -1009: return "CL_D3D11_RESOURCE_NOT_ACQUIRED_KHR";
    case -1010: return "CL_INVALID_DX9_MEDIA_ADAPTER_KHR";
    case -1011: return "CL_INVALID_DX9_MEDIA_SURFACE_KHR";
    case -1012: return "CL_DX9_MEDIA_SURFACE_ALREADY_ACQUIRED_KHR";
    case -1013: return "CL_DX9_MEDIA_SURFACE_NOT_ACQUIRED_KHR";
    case -1057: return "CL_DEVICE_PARTITION_FAILED_EXT";
    case -1058: return "CL_INVALID_PARTITION_COUNT_EXT";
    case -1059: return "CL_INVALID_PARTITION_NAME_EXT";
    case -1092: return "CL_EGL_RESOURCE_NOT_ACQUIRED_KHR";
    case -1093: return "CL_INVALID_EGL_OBJECT_KHR";
    case -1094: return "CL_INVALID_ACCELERATOR_INTEL";
    case -1095: return "CL_INVALID_ACCELERATOR_TYPE_INTEL";
    case -1096: return "CL_INVALID_ACCELERATOR_DESCRIPTOR_INTEL";
    case -1097: return "CL_ACCELERATOR_TYPE_NOT_SUPPORTED_INTEL";
    case -1098: return "CL_INVALID_VA_API_MEDIA_ADAPTER_INTEL";
    case -1099: return "CL_INVALID_VA_API_MEDIA_SURFACE_INTEL";
    case -1100: return "CL_VA_API_MEDIA_SURFACE_ALREADY_ACQUIRED_INTEL";
    case -1101: return "CL_VA_API_MEDIA_SURFACE_NOT_ACQUIRED_INTEL";
    case -1108: return "CL_COMMAND_TERMINATED_ITSELF_WITH_FAILURE_ARM";
    case -1121: return "CL_CONTEXT_TERMINATED_KHR";
    case -1138: return "CL_INVALID_COMMAND_BUFFER_KHR";
    case -1139: return "CL_INVALID_SYNC_POINT_WAIT_LIST_KHR";
    case -1140: return "CL_INCOMPATIBLE_COMMAND_QUEUE_KHR";
    case -1141: return "CL_INVALID_MUTABLE_COMMAND_KHR";
    case -1142: return "CL_INVALID_SEMAPHORE_KHR";
    default: return "unknown OpenCL error";
  }
}

ClError::ClError(const std::string& call, cl_int code, const std::string& detail)
    : std::runtime_error(call + " failed: " + error_name(code) + " (" + std::to_string(code) + ")" +
                         (detail.empty() ? "" : ": " + detail)),
      call_(call),
      code_(code),
      detail_(detail) {}

void check(cl_int code, const char* call) {
  if (code != CL_SUCCESS) throw ClError(call, code);
}

Device::Device(const DeviceInfo& info) : info_(info) {
  const std::vector<::cl::Platform> all = platforms();
  std::vector<::cl::Device> devices;
  if (info.platform_index >= 0 && static_cast<std::size_t>(info.platform_index) < all.size())
    devices = devices_of(all[static_cast<std::size_t>(info.platform_index)]);
  if (info.device_index < 0 || static_cast<std::size_t>(info.device_index) >= devices.size())
    throw InputError::value("device", "no OpenCL device " + std::to_string(info.platform_index) +
                                          ":" + std::to_string(info.device_index) + " ('" +
                                          info.name + "'); " + available(list_devices()));
  device_ = devices[static_cast<std::size_t>(info.device_index)];
  const std::string where = "opening device '" + info.name + "'";
  const std::string name = checked(where, [&] { return clean(device_.getInfo<CL_DEVICE_NAME>()); });
  if (name != info.name)
    throw InputError::value("device", "device " + std::to_string(info.platform_index) + ":" +
                                          std::to_string(info.device_index) + " is now '" + name +
                                          "', not '" + info.name + "' (the device list changed)");
  context_ = checked(where, [&] { return ::cl::Context(device_); });
  queue_ = checked(where, [&] { return ::cl::CommandQueue(context_, device_); });
}

::cl::Program Device::build(const std::string& kernel_file, const std::string& options) {
  const auto key = std::make_pair(kernel_file, options);
  if (auto it = programs_.find(key); it != programs_.end()) return it->second;
  // The embedded source already starts with its own #line directive (kernels/embed_kernels.cmake).
  ::cl::Program program = build_source(kernel_file, kernels::source(kernel_file), options);
  programs_.emplace(key, program);
  return program;
}

::cl::Program Device::build_source(const std::string& name, const std::string& source,
                                   const std::string& options) {
  const std::string text = "#line 1 \"" + name + "\"\n" + source;
  ::cl::Program program =
      checked("creating program " + name, [&] { return ::cl::Program(context_, text); });
  const cl_int err = clBuildProgram(program(), 1, &device_(), options.c_str(), nullptr, nullptr);
  if (err == CL_SUCCESS) return program;

  // The log explains a failure; fetch it with a raw call so that a failing query cannot hide the
  // original error.
  std::string log;
  std::size_t size = 0;
  if (clGetProgramBuildInfo(program(), device_(), CL_PROGRAM_BUILD_LOG, 0, nullptr, &size) ==
          CL_SUCCESS &&
      size > 0) {
    log.resize(size);
    if (clGetProgramBuildInfo(program(), device_(), CL_PROGRAM_BUILD_LOG, size, log.data(),
                              nullptr) != CL_SUCCESS)
      log.clear();
  }
  log = clean(log);
  throw ClError("clBuildProgram", err,
                "building " + name + " for device '" + info_.name + "' with options '" + options +
                    "'; build log:\n" + (log.empty() ? "(the device returned no build log)" : log));
}

}  // namespace prt::cl

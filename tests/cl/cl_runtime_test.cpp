// Tests for host/cl/cl_runtime.h: device listing and selection, error names, checked calls, and
// program builds (including the build log of a broken kernel).
//
// CI runs these on PoCL. A machine without any OpenCL device FAILS these tests (never skips):
// the baker cannot run there, and a silent skip would hide a broken CI image.
#include "host/cl/cl_runtime.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <string>

#include "host/core/error.h"

namespace {

// PoCL reads POCL_DEVICES once, when the first OpenCL call loads it, so this must run before
// any test: a static initialiser runs before main(). "basic pthread" gives two CPU devices, so
// the selection tests see more than one device even on a machine without a GPU. On other
// platforms the variable is ignored.
const bool kPoclDevicesSet = [] { return setenv("POCL_DEVICES", "basic pthread", 1) == 0; }();

using prt::cl::ClError;
using prt::cl::DeviceInfo;

constexpr const char* kNoDeviceHelp =
    "no OpenCL device: install an OpenCL ICD (CI uses PoCL, package pocl-opencl-icd); the "
    "OpenCL tests fail rather than skip on such a machine";

std::vector<DeviceInfo> devices_or_fail() {
  std::vector<DeviceInfo> all = prt::cl::list_devices();
  EXPECT_FALSE(all.empty()) << kNoDeviceHelp;
  return all;
}

// Position of `info` in list_devices().
int position_of(const std::vector<DeviceInfo>& all, const DeviceInfo& info) {
  for (std::size_t i = 0; i < all.size(); ++i)
    if (all[i].platform_index == info.platform_index && all[i].device_index == info.device_index)
      return static_cast<int>(i);
  return -1;
}

TEST(ClRuntime, ListDevicesHasSaneFields) {
  ASSERT_TRUE(kPoclDevicesSet);
  const auto all = devices_or_fail();
  ASSERT_FALSE(all.empty()) << kNoDeviceHelp;
  const std::set<std::string> types = {"gpu", "cpu", "accelerator", "custom", "other"};
  std::set<std::pair<int, int>> positions;
  for (const DeviceInfo& d : all) {
    SCOPED_TRACE(prt::cl::describe(d, position_of(all, d)));
    EXPECT_FALSE(d.platform.empty());
    EXPECT_FALSE(d.name.empty());
    EXPECT_FALSE(d.vendor.empty());
    EXPECT_EQ(d.version.rfind("OpenCL ", 0), 0u) << d.version;  // the spec's required prefix
    EXPECT_FALSE(d.driver.empty());
    EXPECT_TRUE(types.count(d.type)) << d.type;
    EXPECT_GE(d.compute_units, 1u);
    EXPECT_GT(d.global_memory, 0u);
    EXPECT_GT(d.max_alloc, 0u);
    EXPECT_LE(d.max_alloc, d.global_memory);
    // OpenCL 1.2 requires at least 32 KiB of local memory for non-custom devices.
    EXPECT_GE(d.local_memory, 32u * 1024u);
    EXPECT_GE(d.platform_index, 0);
    EXPECT_GE(d.device_index, 0);
    EXPECT_TRUE(positions.insert({d.platform_index, d.device_index}).second) << "duplicate";
    EXPECT_NE(d.name.back(), '\0');  // a driver's trailing NUL is stripped
  }
}

TEST(ClRuntime, PoclDevicesGivesTwoDevices) {
  // The two-device tests (here and in sh_kernel_test) depend on POCL_DEVICES taking effect.
  const auto all = devices_or_fail();
  ASSERT_GE(all.size(), 2u) << "POCL_DEVICES=\"basic pthread\" should give two PoCL devices";
}

TEST(ClRuntime, SelectByIndexAndPlatformDevice) {
  const auto all = devices_or_fail();
  ASSERT_GE(all.size(), 2u);
  for (std::size_t i = 0; i < all.size(); ++i) {
    const auto by_index = prt::cl::select_devices(std::to_string(i));
    ASSERT_EQ(by_index.size(), 1u);
    EXPECT_EQ(position_of(all, by_index[0]), static_cast<int>(i));
    const auto by_pd = prt::cl::select_devices(std::to_string(all[i].platform_index) + ":" +
                                               std::to_string(all[i].device_index));
    ASSERT_EQ(by_pd.size(), 1u);
    EXPECT_EQ(position_of(all, by_pd[0]), static_cast<int>(i));
  }
}

TEST(ClRuntime, SelectDefaultPrefersGpu) {
  const auto all = devices_or_fail();
  ASSERT_FALSE(all.empty());
  int expected = 0;
  for (std::size_t i = 0; i < all.size(); ++i)
    if (all[i].type == "gpu") {
      expected = static_cast<int>(i);
      break;
    }
  for (const char* spec : {"", "default", " DEFAULT "}) {
    const auto chosen = prt::cl::select_devices(spec);
    ASSERT_EQ(chosen.size(), 1u) << "'" << spec << "'";
    EXPECT_EQ(position_of(all, chosen[0]), expected) << "'" << spec << "'";
  }
}

TEST(ClRuntime, SelectByTypeAndAll) {
  const auto all = devices_or_fail();
  ASSERT_FALSE(all.empty());
  EXPECT_EQ(prt::cl::select_devices("all").size(), all.size());
  for (const char* type : {"cpu", "gpu", "accelerator"}) {
    std::size_t count = 0;
    for (const DeviceInfo& d : all) count += d.type == type;
    if (count > 0) {
      const auto chosen = prt::cl::select_devices(type);
      EXPECT_EQ(chosen.size(), count) << type;
      for (const DeviceInfo& d : chosen) EXPECT_EQ(d.type, type);
    } else {
      EXPECT_THROW(prt::cl::select_devices(type), prt::InputError) << type;
    }
  }
  // PoCL's devices are CPUs; on the CI image "cpu" must find both.
  EXPECT_GE(prt::cl::select_devices("CPU").size(), 1u);
}

TEST(ClRuntime, SelectByNameSubstringIgnoresCase) {
  const auto all = devices_or_fail();
  ASSERT_FALSE(all.empty());
  for (std::size_t i = 0; i < all.size(); ++i) {
    // The full name, upper-cased, must select at least this device and only devices whose name
    // contains it.
    std::string upper = all[i].name;
    for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    const auto chosen = prt::cl::select_devices(upper);
    EXPECT_NE(std::find_if(chosen.begin(), chosen.end(),
                           [&](const DeviceInfo& d) { return position_of(all, d) == int(i); }),
              chosen.end())
        << upper;
    for (const DeviceInfo& d : chosen) EXPECT_NE(d.name.find(all[i].name), std::string::npos);
  }
  // PoCL names its devices after the driver ("pthread-<cpu>", "basic-<cpu>").
  bool pocl = false;
  for (const DeviceInfo& d : all) pocl |= d.name.rfind("pthread", 0) == 0;
  if (pocl) {
    const auto chosen = prt::cl::select_devices("PThread");
    ASSERT_EQ(chosen.size(), 1u);
    EXPECT_EQ(chosen[0].name.rfind("pthread", 0), 0u);
  }
}

TEST(ClRuntime, SelectCommaListKeepsOrderAndDeduplicates) {
  const auto all = devices_or_fail();
  ASSERT_GE(all.size(), 2u);
  const auto reversed = prt::cl::select_devices("1, 0");
  ASSERT_EQ(reversed.size(), 2u);
  EXPECT_EQ(position_of(all, reversed[0]), 1);
  EXPECT_EQ(position_of(all, reversed[1]), 0);
  EXPECT_EQ(prt::cl::select_devices("0,0").size(), 1u);
  EXPECT_EQ(prt::cl::select_devices("all,0").size(), all.size());
  const auto mixed = prt::cl::select_devices("0," + std::to_string(all[1].platform_index) + ":" +
                                             std::to_string(all[1].device_index));
  ASSERT_EQ(mixed.size(), 2u);
  EXPECT_EQ(position_of(all, mixed[1]), 1);
}

TEST(ClRuntime, BadSpecGivesInputErrorListingDevices) {
  const auto all = devices_or_fail();
  ASSERT_FALSE(all.empty());
  const std::string too_big = std::to_string(all.size());
  for (const std::string& spec :
       {std::string("no-such-device-xyz"), too_big, std::string("7:0"), std::string("0,"),
        std::string("0,,1"), std::string("99999999999999999999"), std::string("0,nope")}) {
    try {
      prt::cl::select_devices(spec);
      ADD_FAILURE() << "spec '" << spec << "' selected something";
    } catch (const prt::InputError& e) {
      EXPECT_EQ(e.subject(), "device");
      const std::string what = e.what();
      EXPECT_NE(what.find("available devices"), std::string::npos) << what;
      for (const DeviceInfo& d : all) EXPECT_NE(what.find(d.name), std::string::npos) << what;
    }
  }
}

TEST(ClRuntime, ErrorNames) {
  EXPECT_STREQ(prt::cl::error_name(0), "CL_SUCCESS");
  EXPECT_STREQ(prt::cl::error_name(-1), "CL_DEVICE_NOT_FOUND");
  EXPECT_STREQ(prt::cl::error_name(-5), "CL_OUT_OF_RESOURCES");
  EXPECT_STREQ(prt::cl::error_name(-11), "CL_BUILD_PROGRAM_FAILURE");
  EXPECT_STREQ(prt::cl::error_name(-30), "CL_INVALID_VALUE");
  EXPECT_STREQ(prt::cl::error_name(-54), "CL_INVALID_WORK_GROUP_SIZE");
  EXPECT_STREQ(prt::cl::error_name(-61), "CL_INVALID_BUFFER_SIZE");
  EXPECT_STREQ(prt::cl::error_name(-68), "CL_INVALID_DEVICE_PARTITION_COUNT");  // 1.2
  EXPECT_STREQ(prt::cl::error_name(-70), "CL_INVALID_DEVICE_QUEUE");            // 2.0
  EXPECT_STREQ(prt::cl::error_name(-72), "CL_MAX_SIZE_RESTRICTION_EXCEEDED");   // 3.0
  EXPECT_STREQ(prt::cl::error_name(-1001), "CL_PLATFORM_NOT_FOUND_KHR");
  EXPECT_STREQ(prt::cl::error_name(-20), "unknown OpenCL error");  // a gap in the numbering
  EXPECT_STREQ(prt::cl::error_name(12345), "unknown OpenCL error");
  // Every code from -1 to -19 and -30 to -72 is named (no gaps in cl.h 3.0 there).
  for (int code = -1; code >= -72; --code) {
    if (code < -19 && code > -30) continue;
    EXPECT_STRNE(prt::cl::error_name(code), "unknown OpenCL error") << code;
  }
}

TEST(ClRuntime, ClErrorMessage) {
  const ClError plain("clEnqueueNDRangeKernel", -5);
  EXPECT_STREQ(plain.what(), "clEnqueueNDRangeKernel failed: CL_OUT_OF_RESOURCES (-5)");
  EXPECT_EQ(plain.call(), "clEnqueueNDRangeKernel");
  EXPECT_EQ(plain.code(), -5);
  const ClError detailed("clCreateBuffer", -61, "output buffer");
  EXPECT_STREQ(detailed.what(),
               "clCreateBuffer failed: CL_INVALID_BUFFER_SIZE (-61): output buffer");
  EXPECT_THROW(prt::cl::check(-36, "clFinish"), ClError);
  EXPECT_NO_THROW(prt::cl::check(0, "clFinish"));
}

TEST(ClRuntime, CheckedTurnsBindingErrorsIntoClError) {
  const auto all = devices_or_fail();
  ASSERT_FALSE(all.empty());
  prt::cl::Device device(all[0]);
  try {
    // A zero-sized buffer is CL_INVALID_BUFFER_SIZE by the specification.
    prt::cl::checked("zero-sized test buffer",
                     [&] { return ::cl::Buffer(device.context(), CL_MEM_READ_WRITE, 0); });
    ADD_FAILURE() << "a zero-sized buffer was created";
  } catch (const ClError& e) {
    EXPECT_EQ(e.call(), "clCreateBuffer");
    EXPECT_EQ(e.code(), CL_INVALID_BUFFER_SIZE);
    EXPECT_NE(std::string(e.what()).find("zero-sized test buffer"), std::string::npos);
  }
}

TEST(ClRuntime, DeviceOpensAndBuildsAndCaches) {
  const auto all = devices_or_fail();
  ASSERT_FALSE(all.empty());
  prt::cl::Device device(all[0]);
  EXPECT_EQ(device.info().name, all[0].name);
  EXPECT_EQ(device.device().getInfo<CL_DEVICE_NAME>().c_str(), all[0].name);
  const ::cl::Program first = device.build("sh_eval.cl");
  const ::cl::Program again = device.build("sh_eval.cl");
  EXPECT_EQ(first(), again());  // cached: the same program object, not a second compile
  EXPECT_NO_THROW(::cl::Kernel(first, "sh_eval"));
  EXPECT_THROW(device.build("no_such_kernel.cl"), std::out_of_range);
}

TEST(ClRuntime, BrokenKernelGivesClErrorWithBuildLog) {
  const auto all = devices_or_fail();
  ASSERT_FALSE(all.empty());
  prt::cl::Device device(all[0]);
  // A syntax error: the ';' missing at the end of line 2. Only the compiler's diagnostic can
  // know that position ("broken_test.cl:2:", via the #line that build_source prepends), so it
  // reaching the message proves the build log was attached, not just the error code.
  const std::string broken =
      "__kernel void broken(__global float* out) {\n"
      "  float prt_broken_marker = 1.0f\n"
      "  out[0] = prt_broken_marker;\n"
      "}\n";
  try {
    device.build_source("broken_test.cl", broken);
    ADD_FAILURE() << "the broken kernel compiled";
  } catch (const ClError& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.call(), "clBuildProgram");
    EXPECT_EQ(e.code(), CL_BUILD_PROGRAM_FAILURE) << what;
    EXPECT_NE(what.find("CL_BUILD_PROGRAM_FAILURE"), std::string::npos) << what;
    EXPECT_NE(what.find("build log"), std::string::npos) << what;
    EXPECT_NE(what.find("broken_test.cl"), std::string::npos) << what;  // the #line name
    EXPECT_NE(what.find("broken_test.cl:2:"), std::string::npos) << what;
    EXPECT_NE(what.find("expected ';'"), std::string::npos) << what;  // clang's wording
    EXPECT_NE(what.find(all[0].name), std::string::npos) << what;
  }
}

TEST(ClRuntime, DeviceFromStaleInfoIsInputError) {
  const auto all = devices_or_fail();
  ASSERT_FALSE(all.empty());
  DeviceInfo stale = all[0];
  stale.device_index = 1000;
  EXPECT_THROW(prt::cl::Device{stale}, prt::InputError);
  DeviceInfo renamed = all[0];
  renamed.name = "not the device at this position";
  EXPECT_THROW(prt::cl::Device{renamed}, prt::InputError);
}

// No OpenCL platform at all (the ICD loader finds no vendor, CL_PLATFORM_NOT_FOUND_KHR or zero
// platforms): list_devices is empty, not an error, and select_devices explains what is missing.
// The loader reads its vendor list once per process, so the check runs in a fresh child process
// ("threadsafe" death tests re-execute this binary) whose OCL_ICD_VENDORS names an empty
// directory (honoured by both ocl-icd and the Khronos loader).
TEST(ClRuntimeDeathTest, NoPlatformMeansNoDevicesNotAnError) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  const char* base = std::getenv("PRT_TEST_TMP");
  const std::filesystem::path empty =
      std::filesystem::path(base && *base ? base
                                          : std::filesystem::temp_directory_path().string()) /
      "cl_runtime_test_no_icd";
  std::filesystem::create_directories(empty);
  ASSERT_EQ(setenv("OCL_ICD_VENDORS", empty.c_str(), 1), 0);
  EXPECT_EXIT(
      {
        int status = 0;
        try {
          if (!prt::cl::list_devices().empty()) status |= 1;
        } catch (const std::exception&) {
          status |= 2;  // an error instead of an empty list
        }
        try {
          prt::cl::select_devices("");
          status |= 4;
        } catch (const prt::InputError& e) {
          if (std::string(e.what()).find("no OpenCL device") == std::string::npos) status |= 8;
        }
        std::exit(status);
      },
      ::testing::ExitedWithCode(0), "");
  unsetenv("OCL_ICD_VENDORS");
}

}  // namespace

// Fuzz target: environment maps (OpenEXR or stb_image, then the map checks), then their SH
// projection. Built once per format, PRT_FUZZ_EXTENSION naming it (".exr", ".hdr";
// tests/fuzz/CMakeLists.txt).
#include "host/lighting/environment.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return prt::fuzz::read_input(data, size, PRT_FUZZ_EXTENSION, [](const std::string& path) {
    const prt::lighting::Environment env = prt::lighting::load_environment(path);
    (void)prt::lighting::environment_lighting(env, 3);
  });
}

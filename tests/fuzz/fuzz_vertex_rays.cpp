// Fuzz target: the --vertex-rays reader, for a mesh of 16 vertices.
#include "host/io/vertex_rays.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return prt::fuzz::read_input(
      data, size, ".txt", [](const std::string& path) { (void)prt::read_vertex_rays(path, 16); });
}

// Fuzz target: the .prtb reader, then the statistics `prt info` prints of what it accepts.
#include "host/io/bake_file.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return prt::fuzz::read_input(data, size, ".prtb", [](const std::string& path) {
    const prt::BakeFile file = prt::read_bake(path);
    (void)prt::transfer_stats(file);
  });
}

// Fuzz target: the .cpca reader.
#include "host/io/cpca_file.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return prt::fuzz::read_input(data, size, ".cpca",
                               [](const std::string& path) { (void)prt::read_cpca(path); });
}

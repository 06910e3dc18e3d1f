// The harness every fuzz target shares: libFuzzer's bytes become a file, because every reader of
// the project takes a path (and refuses anything but a regular file), and the reader's documented
// refusal of bad input (InputError) is the expected outcome. Anything else escapes: another
// exception type ends the process through std::terminate, which libFuzzer reports as a crash, as
// it does a sanitizer's finding, a timeout or memory past -rss_limit_mb.
#pragma once
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "host/core/error.h"

namespace prt::fuzz {

// Writes `size` bytes to this process's input file, named with `extension` (".obj", ".prtb",
// ...; readers choose formats by it), under $TMPDIR; the same path on every call. Aborts when
// the file cannot be written (the harness's fault, not the reader's).
inline std::string input_file(const std::uint8_t* data, std::size_t size, const char* extension) {
  static const std::string path = (std::filesystem::temp_directory_path() /
                                   ("prt-fuzz-" + std::to_string(::getpid()) + extension))
                                      .string();
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f || (size > 0 && std::fwrite(data, 1, size, f) != size) || std::fclose(f) != 0) {
    std::perror(path.c_str());
    std::abort();
  }
  return path;
}

// Runs read(path) on the input written as a file with `extension`; InputError is a pass.
template <class Read>
int read_input(const std::uint8_t* data, std::size_t size, const char* extension, Read read) {
  const std::string path = input_file(data, size, extension);
  try {
    read(path);
  } catch (const InputError&) {
  }
  return 0;
}

}  // namespace prt::fuzz

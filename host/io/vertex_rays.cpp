#include "host/io/vertex_rays.h"

#include <exception>
#include <fstream>

#include "host/core/error.h"
#include "host/io/atomic_file.h"

namespace prt {

std::vector<int> read_vertex_rays(const std::string& path, std::size_t vertices) {
  require_regular_input(path);
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open the --vertex-rays file");
  std::vector<int> counts;
  std::string token;
  while (counts.size() <= vertices && in >> token) {
    std::size_t used = 0;
    long long value = 0;
    try {
      value = std::stoll(token, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != token.size() || value < 1 || value > (1 << 24))
      throw InputError(path, "entry " + std::to_string(counts.size()) + " ('" +
                                 token.substr(0, 32) + (token.size() > 32 ? "..." : "") +
                                 "') is not a ray count in [1, 16777216]");
    counts.push_back(static_cast<int>(value));
  }
  if (counts.size() != vertices)
    throw InputError(path, (counts.size() > vertices ? "has more than " : "has ") +
                               std::to_string(std::min(counts.size(), vertices)) +
                               " ray counts for a mesh of " + std::to_string(vertices) +
                               " vertices");
  return counts;
}

}  // namespace prt

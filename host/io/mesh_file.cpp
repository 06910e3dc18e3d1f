#include "host/io/mesh_file.h"

#include "host/io/atomic_file.h"
#include "host/mesh/mesh_io.h"

namespace prt {

void save_mesh(const std::string& path, const Mesh& mesh) {
  const std::string bytes = encode_mesh(path, mesh);
  write_file_atomically(path, bytes.data(), bytes.size());
}

}  // namespace prt

// Fuzz target: the mesh readers (census, OpenMesh's reader, validation), then the frames the bake
// computes from what they accept. Built once per format, PRT_FUZZ_EXTENSION naming it (".obj",
// ".ply", ".off", ".stl", ".gltf", ".glb"; tests/fuzz/CMakeLists.txt). A .gltf input is one file:
// its buffers are data URIs (an external one resolves against the input's temporary directory).
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_io.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return prt::fuzz::read_input(data, size, PRT_FUZZ_EXTENSION, [](const std::string& path) {
    prt::LoadedMesh loaded = prt::load_mesh(path);
    prt::compute_frames(loaded.mesh);
  });
}

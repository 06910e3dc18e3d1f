// Writes the seed corpus of every fuzz target (tests/fuzz/corpus/<target>/seed-*) with the
// project's own writers, plus hand-written variants the writers never produce (ASCII PLY and
// STL, OBJ polygons with texture and normal indices). Run once after a format changes:
//   build/tests/fuzz/fuzz_write_seeds tests/fuzz/corpus
// Every seed is small (fuzzing mutates short inputs faster) and valid: each reader accepts it.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "host/io/bake_file.h"
#include "host/io/cpca_file.h"
#include "host/io/gltf_export.h"
#include "host/io/image_io.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_io.h"
#include "tests/test_bake.h"

namespace {

namespace fs = std::filesystem;

void put(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << bytes;
}

std::string bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

prt::Mesh tetrahedron() {
  prt::Mesh m;
  m.positions = {{1, 1, 1}, {-1, -1, 1}, {-1, 1, -1}, {1, -1, -1}};
  m.triangles = {{0, 1, 2}, {0, 3, 1}, {0, 2, 3}, {1, 3, 2}};
  return m;
}

void meshes(const fs::path& root) {
  prt::Mesh m = tetrahedron();
  for (const char* ext : {".obj", ".ply", ".off", ".stl"}) {
    const fs::path dir = root / (std::string("fuzz_mesh_") + (ext + 1));
    put(dir, std::string("seed-tetrahedron") + ext, prt::encode_mesh(std::string("seed") + ext, m));
    prt::Mesh framed = m;
    prt::compute_frames(framed);
    put(dir, std::string("seed-normals") + ext,
        prt::encode_mesh(std::string("seed") + ext, framed));
  }
  put(root / "fuzz_mesh_obj", "seed-polygons.obj",
      "# a quad and a triangle with texture and normal indices\n"
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\n"
      "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n"
      "f 1/1/1 2/2/1 3/3/1 4/4/1\nf -5/1 -4/2 -1/3\ng part\nf 2//1 3//1 5//1\n");
  put(root / "fuzz_mesh_ply", "seed-ascii.ply",
      "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
      "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n4 0 1 2 3\n");
  put(root / "fuzz_mesh_stl", "seed-ascii.stl",
      "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
      "endloop\nendfacet\nfacet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\n"
      "vertex 0 1 0\nendloop\nendfacet\nendsolid t\n");
  put(root / "fuzz_mesh_off", "seed-quad.off",
      "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  // The tetrahedron as glTF with its buffer in a data URI (a fuzzer input is one file): the 4
  // positions (48 bytes), then the 12 unsigned short indices (24 bytes), base64.
  put(root / "fuzz_mesh_gltf", "seed-tetrahedron.gltf",
      R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],)"
      R"("nodes":[{"mesh":0,"translation":[0,0,1]}],)"
      R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],)"
      R"("buffers":[{"byteLength":72,"uri":"data:application/octet-stream;base64,)"
      R"(AACAPwAAgD8AAIA/AACAvwAAgL8AAIA/AACAvwAAgD8AAIC/AACAPwAAgL8AAIC/AAABAAIAAAADAAEAAAACAAMAAQADAAIA"}],)"
      R"("bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":48,"target":34962},)"
      R"({"buffer":0,"byteOffset":48,"byteLength":24,"target":34963}],)"
      R"("accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3",)"
      R"("min":[-1,-1,-1],"max":[1,1,1]},)"
      R"({"bufferView":1,"componentType":5123,"count":12,"type":"SCALAR"}]})"
      "\n");
}

void transfer_files(const fs::path& root, const fs::path& tmp) {
  struct Case {
    const char* name;
    prt::test::RandomBake r;
  };
  prt::test::RandomBake diffuse;
  diffuse.light_order = 2;
  diffuse.vertices = 4;
  diffuse.triangles = 4;
  diffuse.random_triangles = false;
  prt::test::RandomBake exit = diffuse;
  exit.kind = prt::TransferKind::Exit;
  exit.exit_order = 2;
  exit.channels = 3;
  prt::test::RandomBake incident = diffuse;
  incident.kind = prt::TransferKind::Incident;
  for (const Case& c : {Case{"diffuse", diffuse}, Case{"exit", exit}, Case{"incident", incident}}) {
    const prt::BakeFile bake = prt::test::random_bake(c.r, 7);
    const fs::path prtb = tmp / "seed.prtb", cpca = tmp / "seed.cpca";
    prt::write_bake(prtb.string(), bake);
    put(root / "fuzz_bake_file", std::string("seed-") + c.name + ".prtb", bytes_of(prtb));
    for (int pca : {0, 1}) {
      prt::cpca::Options o;
      o.clusters = 2;
      o.pca = pca;
      o.threads = 1;
      prt::cpca::Stats stats;
      const prt::cpca::Model model = prt::compress_bake(bake, o, &stats);
      prt::CpcaFile file = prt::make_cpca_file(bake, model, stats, o, pca == 1);
      if (pca == 1) {  // version 3's section 5 fields: coherence figures and two superclusters
        file.header.coherence = 0.05;
        file.header.superclusters = static_cast<std::uint32_t>(model.clusters);
        file.header.max_clusters_per_draw = 1;
        file.supercluster_of.resize(model.clusters);
        for (std::size_t k = 0; k < model.clusters; ++k)
          file.supercluster_of[k] = static_cast<std::uint32_t>(model.clusters - 1 - k);
      }
      prt::write_cpca(cpca.string(), file);
      put(root / "fuzz_cpca_file",
          std::string("seed-") + c.name + "-pca" + std::to_string(pca) + ".cpca", bytes_of(cpca));
      if (pca == 1)  // the glTF export (host/io/gltf_export.h) is also a mesh input
        put(root / "fuzz_mesh_glb", std::string("seed-") + c.name + "-export.glb",
            prt::encode_cpca_gltf(file, "seed.glb"));
    }
  }
}

void maps(const fs::path& root, const fs::path& tmp) {
  prt::Image map;
  map.width = 8;
  map.height = 4;
  map.rgb.resize(3 * 8 * 4);
  for (std::size_t i = 0; i < map.rgb.size(); ++i) map.rgb[i] = 0.05f * float(i % 17) + 0.01f;
  for (prt::ExrCompression c :
       {prt::ExrCompression::None, prt::ExrCompression::RLE, prt::ExrCompression::ZIPS,
        prt::ExrCompression::ZIP, prt::ExrCompression::PIZ, prt::ExrCompression::PXR24,
        prt::ExrCompression::B44, prt::ExrCompression::DWAA}) {
    const fs::path p = tmp / "seed.exr";
    prt::write_exr(p.string(), map, c);
    put(root / "fuzz_environment_exr", std::string("seed-") + prt::to_string(c) + ".exr",
        bytes_of(p));
  }
  for (int width : {8, 4}) {  // RLE scanlines at 8, flat below
    prt::Image m = map;
    m.width = width;
    m.height = width / 2;
    m.rgb.resize(3 * std::size_t(m.width) * m.height);
    const fs::path p = tmp / "seed.hdr";
    prt::write_hdr(p.string(), m);
    put(root / "fuzz_environment_hdr", "seed-" + std::to_string(width) + ".hdr", bytes_of(p));
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s CORPUS_DIR\n", argv[0]);
    return 1;
  }
  const fs::path root = argv[1];
  const fs::path tmp = fs::temp_directory_path() / "prt-fuzz-seeds";
  fs::create_directories(tmp);
  meshes(root);
  transfer_files(root, tmp);
  maps(root, tmp);
  put(root / "fuzz_vertex_rays", "seed-16.txt",
      "64 64 128 1\n256 64 64 64\n16777216 2 3 4\n\t5 6 7 8\n");
  put(root / "fuzz_vertex_rays", "seed-short.txt", "64 64\n");
  fs::remove_all(tmp);
  return 0;
}

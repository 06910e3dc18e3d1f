# Files: atomic replacement, what the system reports (memory, disk), the shared binary machinery, .prtb, .cpca, .npy, the .glb export, images (OpenEXR,
# stb) and charts (cairo).
add_library(prt_io STATIC
  atomic_file.cpp
  binary_format.cpp
  bake_file.cpp
  cpca_file.cpp
  npy.cpp
  npz.cpp
  image_io.cpp
  mesh_file.cpp
  gltf_export.cpp
  vertex_rays.cpp
  vertex_albedo.cpp
  plot.cpp
  system_resources.cpp
)
target_link_libraries(prt_io PUBLIC prt_core prt_mesh prt_cpca PRIVATE prt_warnings OpenEXR::OpenEXR
  PkgConfig::STB PkgConfig::CAIRO ZLIB::ZLIB)

# Meshes: the Mesh type, OpenMesh loading, glTF loading (tinygltf, compiled in tiny_gltf.cpp), validation, frames, subdivision, generators,
# the convexity proof, the power-of-two rescaling that ray tracing needs.
add_library(prt_mesh STATIC
  mesh_io.cpp
  mesh_gltf.cpp
  tiny_gltf.cpp
  mesh_census.cpp
  mesh_validate.cpp
  mesh_frames.cpp
  mesh_subdivide.cpp
  mesh_gen.cpp
  mesh_convexity.cpp
  mesh_scale.cpp
)
target_link_libraries(prt_mesh PUBLIC prt_core PRIVATE prt_warnings OpenMeshCore OpenMeshTools)
# tinygltf 2.7 (libtinygltf-dev): header only for us (host/mesh/tiny_gltf.h); its implementation is
# compiled into this library, so Debian's libtinygltf.so is not linked.
get_target_property(prt_tinygltf_include TinyGLTF::TinyGLTF INTERFACE_INCLUDE_DIRECTORIES)
target_include_directories(prt_mesh SYSTEM PUBLIC ${prt_tinygltf_include})
target_link_libraries(prt_mesh PUBLIC nlohmann_json::nlohmann_json)

# Meshes: the Mesh type, OpenMesh loading, validation, frames, subdivision, generators,
# the convexity proof, the power-of-two rescaling that ray tracing needs.
add_library(prt_mesh STATIC
  mesh_io.cpp
  mesh_census.cpp
  mesh_validate.cpp
  mesh_frames.cpp
  mesh_subdivide.cpp
  mesh_gen.cpp
  mesh_convexity.cpp
  mesh_scale.cpp
)
target_link_libraries(prt_mesh PUBLIC prt_core PRIVATE prt_warnings OpenMeshCore OpenMeshTools)

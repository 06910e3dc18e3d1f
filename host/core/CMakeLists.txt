# The pure math core: SH, rotation, projection, Gram matrices, quadrature, sampling, BRDFs and
# their samplers, the error types, and the one parallel loop (parallel.h). Only Eigen and the
# standard library; no I/O, no mesh.
add_library(prt_core STATIC
  sh.cpp
  sh_rotation.cpp
  sh_projection.cpp
  hemisphere_gram.cpp
  quadrature.cpp
  sh_check.cpp
  sampling.cpp
  brdf.cpp
  dipole.cpp
  brdf_sampling.cpp
  exit_kernel.cpp
  transfer.cpp
  colour.cpp
)
target_include_directories(prt_core PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/prt>)
target_link_libraries(prt_core PUBLIC Eigen3::Eigen Threads::Threads PRIVATE prt_warnings)

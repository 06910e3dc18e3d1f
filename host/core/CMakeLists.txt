# The pure math core: SH, rotation, projection, Gram matrices, quadrature, sampling, BRDFs and
# their samplers, the error types. Only Eigen; no I/O, no mesh, no threads.
add_library(prt_core STATIC
  sh.cpp
  sh_rotation.cpp
  sh_projection.cpp
  hemisphere_gram.cpp
  quadrature.cpp
  sh_check.cpp
  sampling.cpp
  brdf.cpp
  brdf_sampling.cpp
  exit_kernel.cpp
  transfer.cpp
)
target_include_directories(prt_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(prt_core PUBLIC Eigen3::Eigen PRIVATE prt_warnings)

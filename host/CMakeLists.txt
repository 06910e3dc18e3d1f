# host/: the math core, mesh handling, OpenCL orchestration, file formats and the command line.
# One library per layer so that each consumer links only what it needs: the viewer (render/)
# links prt_core and prt_io, never prt_cl or Embree.

# Pure math core: SH, quadrature, projections, Gram matrices. Only Eigen, no I/O types.
add_library(prt_core STATIC
  sh.cpp
  sh_rotation.cpp
  sh_projection.cpp
  hemisphere_gram.cpp
  quadrature.cpp
  sh_check.cpp
  env_distribution.cpp
  sampling.cpp
  brdf.cpp
  brdf_sampling.cpp
  exit_kernel.cpp
  cpca.cpp
)
target_include_directories(prt_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(prt_core PUBLIC Eigen3::Eigen PRIVATE prt_warnings Threads::Threads)

# Image input/output: OpenEXR (every compression it supports) and Radiance .hdr through stb.
add_library(prt_io STATIC
  image_io.cpp
  bake_file.cpp
  npy.cpp
  atomic_file.cpp
  cpca_file.cpp
  binary_format.cpp
  plot.cpp
)
target_link_libraries(prt_io PUBLIC prt_core PRIVATE prt_warnings OpenEXR::OpenEXR PkgConfig::STB
  ZLIB::ZLIB)

# Mesh pipeline: OpenMesh load, validation, frames, subdivision, generators.
add_library(prt_mesh STATIC
  mesh_io.cpp
  mesh_validate.cpp
  mesh_frames.cpp
  mesh_subdivide.cpp
  mesh_gen.cpp
  mesh_convexity.cpp
)
target_link_libraries(prt_mesh PUBLIC prt_core PRIVATE prt_warnings OpenMeshCore OpenMeshTools)

# OpenCL runtime: device listing and selection, checked calls, program builds, kernel drivers.
add_library(prt_cl STATIC
  cl_runtime.cpp
  sh_kernel.cpp
  transfer_kernels.cpp
)
target_link_libraries(prt_cl PUBLIC prt_core OpenCL::OpenCL OpenCL::HeadersCpp
  PRIVATE prt_warnings prt_kernels)
target_compile_definitions(prt_cl PUBLIC CL_HPP_TARGET_OPENCL_VERSION=120
  CL_HPP_MINIMUM_OPENCL_VERSION=120 CL_HPP_ENABLE_EXCEPTIONS)

# Ray casting: the only library that links Embree.
add_library(prt_rays STATIC
  ray_caster.cpp
)
target_link_libraries(prt_rays PUBLIC prt_core PRIVATE prt_warnings embree Threads::Threads)

# The bake: orchestrates rays (prt_rays) and integration kernels (prt_cl) over devices.
add_library(prt_bake STATIC
  bake.cpp
  reference.cpp
)
target_link_libraries(prt_bake PUBLIC prt_core prt_io prt_mesh prt_rays prt_cl
  PRIVATE prt_warnings Threads::Threads)

# prt bake --auto's planners (host/cli/bake_auto.h, compress_auto.h), a library for their tests.
add_library(prt_auto STATIC
  cli/bake_auto.cpp
  cli/compress_auto.cpp
  cli/truncation_probe.cpp
  cli/measure.cpp
)
target_link_libraries(prt_auto PUBLIC prt_bake prt_render PRIVATE prt_warnings)

# The one executable, with subcommands.
add_executable(prt
  cli/main.cpp
  cli/cmd_mesh.cpp
  cli/cmd_devices.cpp
  cli/cmd_env.cpp
  cli/cmd_demo.cpp
  cli/cmd_sh.cpp
  cli/cmd_bake.cpp
  cli/cmd_info.cpp
  cli/cmd_bench.cpp
  cli/cmd_compress.cpp
  cli/cmd_render.cpp
  cli/render_options.cpp
  cli/cmd_tradeoff.cpp
  cli/cmd_reference.cpp
  cli/cmd_view.cpp
)
target_link_libraries(prt PRIVATE prt_warnings prt_core prt_io prt_mesh prt_cl prt_bake
  prt_auto prt_render glfw PkgConfig::IMGUI CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(prt PRIVATE PRT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

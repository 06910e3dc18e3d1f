# OpenCL: the runtime (devices, programs), the SH kernel and the transfer kernels with their
# CPU twins.
add_library(prt_cl STATIC
  cl_runtime.cpp
  dipole_kernel.cpp
  sh_kernel.cpp
  transfer_checks.cpp
  transfer_kernels.cpp
  transfer_rotation.cpp
  transfer_twins.cpp
)
target_link_libraries(prt_cl PUBLIC prt_core prt_rays OpenCL::OpenCL OpenCL::HeadersCpp
  PRIVATE prt_warnings prt_kernels)
target_compile_definitions(prt_cl PUBLIC CL_HPP_TARGET_OPENCL_VERSION=120
  CL_HPP_MINIMUM_OPENCL_VERSION=120 CL_HPP_ENABLE_EXCEPTIONS)

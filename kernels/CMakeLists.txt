# kernels/: OpenCL C sources and the header shared with the host. The build tracks every file
# here: they are embedded into the binary at build time (so `prt` runs from anywhere), and
# editing a .cl file rebuilds the embedding.
set(PRT_KERNEL_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/sh_eval.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/transfer.cl
  ${CMAKE_CURRENT_SOURCE_DIR}/dipole.cl
)
set(PRT_KERNEL_SHARED ${CMAKE_CURRENT_SOURCE_DIR}/prt_shared.h)
set(PRT_KERNEL_EMBED ${CMAKE_CURRENT_BINARY_DIR}/kernels_embedded.cpp)

add_custom_command(
  OUTPUT ${PRT_KERNEL_EMBED}
  COMMAND ${CMAKE_COMMAND} -DOUT=${PRT_KERNEL_EMBED} -DSHARED=${PRT_KERNEL_SHARED}
          "-DSOURCES=${PRT_KERNEL_SOURCES}" -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_kernels.cmake
  DEPENDS ${PRT_KERNEL_SOURCES} ${PRT_KERNEL_SHARED} ${CMAKE_CURRENT_SOURCE_DIR}/embed_kernels.cmake
  COMMENT "Embedding OpenCL kernels"
  VERBATIM)

add_library(prt_kernels STATIC ${PRT_KERNEL_EMBED})
target_include_directories(prt_kernels PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/prt>)

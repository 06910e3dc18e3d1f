# `cmake --install`: the command, the libraries below the GL layer with their headers, a CMake
# package (find_package(prt), cmake/prtConfig.cmake.in) and a man page made by help2man from
# `prt --help`. docs/install.md says what goes where; tests/install builds a consumer against it.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(PRT_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR}/prt)
set(PRT_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/prt)
set(PRT_INSTALLED_LIBRARIES prt_core prt_cpca prt_mesh prt_io prt_lighting prt_rays prt_kernels
  prt_cl prt_bake prt_pipeline prt_render_cpu)
foreach(library IN LISTS PRT_INSTALLED_LIBRARIES)
  string(REGEX REPLACE "^prt_" "" short ${library})
  set_target_properties(${library} PROPERTIES EXPORT_NAME ${short})
endforeach()
# prt_warnings is linked privately (its options never reach a consumer), but a static
# library's private links are part of its exported link interface.
set_target_properties(prt_warnings PROPERTIES EXPORT_NAME warnings)

install(TARGETS prt RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS ${PRT_INSTALLED_LIBRARIES} prt_warnings EXPORT prtTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${PRT_INSTALL_INCLUDEDIR})
foreach(dir host/core host/cpca host/mesh host/io host/lighting host/rays host/cl host/bake
            host/pipeline render/cpu kernels)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${dir}/ DESTINATION ${PRT_INSTALL_INCLUDEDIR}/${dir}
    FILES_MATCHING PATTERN "*.h")
endforeach()
install(EXPORT prtTargets NAMESPACE prt:: DESTINATION ${PRT_INSTALL_CMAKEDIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/prtConfig.cmake.in
  ${PROJECT_BINARY_DIR}/prtConfig.cmake
  INSTALL_DESTINATION ${PRT_INSTALL_CMAKEDIR}
  PATH_VARS PRT_INSTALL_INCLUDEDIR CMAKE_INSTALL_BINDIR)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/prtConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/prtConfig.cmake ${PROJECT_BINARY_DIR}/prtConfigVersion.cmake
  DESTINATION ${PRT_INSTALL_CMAKEDIR})

# The man page: help2man runs the built command (prt --help, prt --version).
find_program(HELP2MAN help2man REQUIRED)
set(PRT_MAN_PAGE ${PROJECT_BINARY_DIR}/prt.1)
add_custom_command(OUTPUT ${PRT_MAN_PAGE}
  COMMAND ${HELP2MAN} --no-info --name "precomputed radiance transfer baker and renderer"
          --output ${PRT_MAN_PAGE} $<TARGET_FILE:prt>
  DEPENDS prt
  COMMENT "Writing the man page (help2man)" VERBATIM)
add_custom_target(prt_man_page ALL DEPENDS ${PRT_MAN_PAGE})
install(FILES ${PRT_MAN_PAGE} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)

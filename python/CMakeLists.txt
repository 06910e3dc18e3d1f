# The Python module `prt` (docs/python.md): pybind11 bindings over the project's static libraries
# (built position-independent: CMAKE_POSITION_INDEPENDENT_CODE in the top-level CMakeLists.txt).
pybind11_add_module(prt_python MODULE
  module.cpp
  arrays.cpp
  mesh.cpp
  bake.cpp
  cpca.cpp
  lighting.cpp
)
set_target_properties(prt_python PROPERTIES OUTPUT_NAME prt
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(prt_python PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(prt_python PRIVATE prt_pipeline prt_warnings)

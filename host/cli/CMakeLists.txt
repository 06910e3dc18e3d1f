# The command line: argument parsing and printing; every computation lives in a library.
add_executable(prt
  main.cpp
  cmd_mesh.cpp
  cmd_devices.cpp
  cmd_env.cpp
  cmd_demo.cpp
  cmd_sh.cpp
  command_job.cpp
  cmd_bake.cpp
  cmd_info.cpp
  cmd_export.cpp
  cmd_bench.cpp
  cmd_bench_subsurface.cpp
  cmd_bench_cpca_search.cpp
  cmd_compress.cpp
  cmd_render.cpp
  render_options.cpp
  cmd_tradeoff.cpp
  cmd_reference.cpp
  cmd_view.cpp
  option_checks.cpp
)
target_link_libraries(prt PRIVATE prt_warnings prt_core prt_io prt_mesh prt_cl prt_bake prt_dist
  prt_pipeline prt_render_cpu prt_render_gl glfw PkgConfig::IMGUI CLI11::CLI11
  nlohmann_json::nlohmann_json)
target_compile_definitions(prt PRIVATE PRT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(prt PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/host)

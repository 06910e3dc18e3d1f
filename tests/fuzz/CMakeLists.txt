# tests/fuzz: one fuzz target per reader (fuzz_*.cpp, each an LLVMFuzzerTestOneInput), with its
# seed corpus and the inputs that once crashed it in corpus/<target>/.
#  - PRT_FUZZ=ON (clang): libFuzzer executables. Each runs as the ctest test fuzz.<target>
#    (label "fuzz") for PRT_FUZZ_SECONDS from its corpus; the inputs it finds go to the build
#    tree (corpus/<target> there), crashes to crash-<target>-*, never into the source tree.
#  - Otherwise: the same targets linked with replay_main.cpp, which runs every corpus file once,
#    as the ctest test fuzz_replay.<target>: the crash regressions stay in every build's suite.
set(PRT_FUZZ_SECONDS 30 CACHE STRING "Seconds each fuzz target runs under ctest (PRT_FUZZ)")

function(prt_add_fuzzer name source)
  cmake_parse_arguments(ARG "" "EXTENSION" "LIBS" ${ARGN})
  set(seeds ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  if(PRT_FUZZ)
    add_executable(${name} ${source})
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    set(work ${CMAKE_CURRENT_BINARY_DIR}/corpus/${name})
    file(MAKE_DIRECTORY ${work})
    add_test(NAME fuzz.${name}
      COMMAND ${name} -max_total_time=${PRT_FUZZ_SECONDS} -rss_limit_mb=2048 -timeout=20
              -print_final_stats=1 -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/crash-${name}-
              ${work} ${seeds})
    math(EXPR limit "${PRT_FUZZ_SECONDS} * 3 + 120")
    set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz TIMEOUT ${limit})
  else()
    add_executable(${name} ${source} replay_main.cpp)
    add_test(NAME fuzz_replay.${name} COMMAND ${name} ${seeds})
  endif()
  target_link_libraries(${name} PRIVATE prt_warnings ${ARG_LIBS})
  if(ARG_EXTENSION)
    target_compile_definitions(${name} PRIVATE PRT_FUZZ_EXTENSION="${ARG_EXTENSION}")
  endif()
endfunction()

foreach(format obj ply off stl gltf glb)
  prt_add_fuzzer(fuzz_mesh_${format} fuzz_mesh.cpp EXTENSION .${format} LIBS prt_mesh)
endforeach()
prt_add_fuzzer(fuzz_bake_file fuzz_bake_file.cpp LIBS prt_io)
prt_add_fuzzer(fuzz_cpca_file fuzz_cpca_file.cpp LIBS prt_io)
foreach(format exr hdr)
  prt_add_fuzzer(fuzz_environment_${format} fuzz_environment.cpp EXTENSION .${format}
    LIBS prt_lighting)
endforeach()
prt_add_fuzzer(fuzz_vertex_rays fuzz_vertex_rays.cpp LIBS prt_io)

# The seed writer (tests/fuzz/write_seeds.cpp): a tool run by hand, not a test.
if(NOT PRT_FUZZ)
  add_executable(fuzz_write_seeds write_seeds.cpp)
  target_link_libraries(fuzz_write_seeds PRIVATE prt_warnings prt_io prt_mesh)
endif()

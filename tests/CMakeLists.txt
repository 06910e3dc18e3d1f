# One GoogleTest executable per concept, named after the file it tests (sh.cpp -> sh_test.cpp).
# Every test case is registered with ctest individually (gtest_discover_tests).
include(GoogleTest)

# prt_add_test(DIR/NAME LIBS... [TIMING FILTER]): tests/DIR/NAME.cpp, the test of the module of
# the same name in the folder of the same name (host/DIR or render/DIR). The cases matching the
# GoogleTest FILTER (patterns joined by ':') are timings, not tests: they carry the ctest label
# "timing", which the default run excludes (scripts/test.sh: ctest -LE timing) and
# `ctest -L timing` runs.
function(prt_add_test path)
  cmake_parse_arguments(ARG "" "TIMING" "" ${ARGN})
  get_filename_component(name ${path} NAME)
  add_executable(${name} ${path}.cpp)
  target_link_libraries(${name} PRIVATE prt_warnings GTest::gtest GTest::gtest_main
    ${ARG_UNPARSED_ARGUMENTS})
  set(env "PRT_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp")
  # Sanitizer build: Mesa's GL driver leaks, and is unloaded (glfwTerminate) before LeakSanitizer
  # reports, so its leaks cannot be named in tests/sanitizers/lsan.supp; the tests that open GL
  # contexts (the GL layer's, and the command line's, whose prt runs render) run without leak
  # detection (address and undefined-behaviour checks stay on).
  set(props ENVIRONMENT "${env}")
  if(PRT_SANITIZE AND path MATCHES "^(render/gl|cli)/")
    list(APPEND props ENVIRONMENT_MODIFICATION "ASAN_OPTIONS=set:detect_leaks=0")
  endif()
  if(ARG_TIMING)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${ARG_TIMING}"
      PROPERTIES ${props})
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER "${ARG_TIMING}"
      PROPERTIES ${props} LABELS timing)
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${props})
  endif()
endfunction()

file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)

# Math core
prt_add_test(core/parallel_test prt_core)
prt_add_test(core/quadrature_test prt_core)
prt_add_test(core/sh_test prt_core)
prt_add_test(core/sh_rotation_test prt_core)
prt_add_test(core/sh_projection_test prt_core)
prt_add_test(core/hemisphere_gram_test prt_core)

prt_add_test(core/sampling_test prt_core)
prt_add_test(core/random_test prt_core)
prt_add_test(core/colour_test prt_core)
prt_add_test(core/brdf_test prt_core TIMING BrdfOperator.Cost*)
prt_add_test(core/dipole_test prt_core)
prt_add_test(core/brdf_sampling_test prt_core)
prt_add_test(core/exit_kernel_test prt_core)
prt_add_test(lighting/env_distribution_test prt_lighting)
prt_add_test(cpca/cpca_test prt_cpca TIMING CpcaBenchmark.*)
prt_add_test(cpca/cpca_share_test prt_cpca)
prt_add_test(cpca/cpca_gemm_test prt_cpca)
prt_add_test(cpca/cpca_bound_test prt_cpca)
prt_add_test(cpca/cpca_neighbours_test prt_cpca)
prt_add_test(cpca/cpca_refit_test prt_cpca)
prt_add_test(cpca/cpca_eigen_test prt_cpca)
prt_add_test(cpca/coherence_test prt_cpca)
prt_add_test(cpca/supercluster_test prt_cpca)

# Image files
prt_add_test(io/atomic_file_test prt_io)
prt_add_test(io/mesh_file_test prt_io prt_mesh)
prt_add_test(io/gltf_export_test prt_io prt_cpca prt_mesh)
prt_add_test(io/vertex_rays_test prt_io)
prt_add_test(io/vertex_albedo_test prt_io)
prt_add_test(io/image_io_test prt_io OpenEXR::OpenEXR)
prt_add_test(io/bake_file_test prt_io)
prt_add_test(io/npy_test prt_io)
prt_add_test(io/npz_test prt_io ZLIB::ZLIB)
prt_add_test(io/cpca_file_test prt_io)
prt_add_test(io/plot_test prt_io)

# Mesh pipeline
prt_add_test(mesh/mesh_io_test prt_mesh prt_io)
prt_add_test(mesh/mesh_gltf_test prt_mesh)
prt_add_test(mesh/mesh_census_test prt_mesh)
prt_add_test(mesh/mesh_validate_test prt_mesh)
prt_add_test(mesh/mesh_frames_test prt_mesh)
prt_add_test(mesh/mesh_subdivide_test prt_mesh)
prt_add_test(mesh/mesh_gen_test prt_mesh)
prt_add_test(mesh/mesh_convexity_test prt_mesh)
prt_add_test(mesh/mesh_scale_test prt_mesh)

# OpenCL (PoCL in CI: a missing device is a failure, never a skip)
prt_add_test(cl/cl_runtime_test prt_cl)
prt_add_test(cl/sh_kernel_test prt_cl)
prt_add_test(cl/dipole_kernel_test prt_cl prt_bake prt_mesh)
prt_add_test(cl/transfer_kernels_test prt_cl prt_rays
  TIMING TransferKernels.Timings:TransferKernelsDouble.ProjectVectorsTimings)

# Rays and the bake
prt_add_test(rays/ray_caster_test prt_rays prt_mesh)
prt_add_test(bake/bake_test prt_bake)
prt_add_test(bake/bake_albedo_test prt_bake)
prt_add_test(bake/subsurface_test prt_bake prt_mesh)
prt_add_test(bake/reference_test prt_bake prt_mesh)
prt_add_test(bake/pifu_test prt_bake prt_mesh)
prt_add_test(bake/bake_share_test prt_bake prt_mesh)
prt_add_test(pipeline/bake_auto_test prt_pipeline prt_mesh)
prt_add_test(pipeline/compress_auto_test prt_pipeline)
prt_add_test(pipeline/footprint_test prt_pipeline prt_mesh)
prt_add_test(pipeline/measure_test prt_pipeline prt_mesh)
prt_add_test(pipeline/orientation_test prt_pipeline prt_mesh)
prt_add_test(pipeline/truncation_probe_test prt_pipeline prt_mesh)

# OpenGL (Xvfb + Mesa in CI: a missing display is a failure, never a skip)
prt_add_test(render/gl/gl_context_test prt_render_gl)
prt_add_test(render/gl/framebuffer_test prt_render_gl)
prt_add_test(render/cpu/shading_test prt_render_cpu TIMING ShadingConstants.Timing)
prt_add_test(render/cpu/lobe_test prt_render_cpu)
prt_add_test(render/gl/gl_program_test prt_render_gl)
prt_add_test(render/gl/sh_glsl_test prt_render_gl)
prt_add_test(render/gl/gl_renderer_test prt_render_gl)
prt_add_test(lighting/environment_test prt_lighting)
prt_add_test(render/cpu/tonemap_test prt_render_cpu)
prt_add_test(render/cpu/false_colour_test prt_render_cpu)
prt_add_test(render/gl/display_test prt_render_gl)
prt_add_test(render/gl/scene_test prt_render_gl prt_mesh prt_bake)

# The command line, end to end
prt_add_test(cli/cli_test prt_io prt_mesh prt_pipeline prt_render_gl nlohmann_json::nlohmann_json)
target_compile_definitions(cli_test PRIVATE PRT_EXE="$<TARGET_FILE:prt>")
add_dependencies(cli_test prt)
# prt export --pifu / --npz / --mesh against NumPy (their PIFu formula written out independently).
# The system's python3 first: python3-numpy is a Debian package (scripts/install-deps.sh).
find_program(PRT_PYTHON3 NAMES python3 HINTS /usr/bin REQUIRED)
add_test(NAME cli_pifu_numpy
  COMMAND ${PRT_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/cli/pifu_test.py $<TARGET_FILE:prt>
    ${CMAKE_CURRENT_BINARY_DIR}/tmp)

# The distributed bake and compression (host/dist, docs/scale.md): the fingerprints and the
# launcher's detection always; `mpirun -n 2 prt bake` and `mpirun -n N prt compress` against
# the single-process files, and the jobs' failures, when PRT_MPI is on (each case a ctest entry with a timeout, so that no failure can
# leave ranks waiting).
prt_add_test(dist/bake_fingerprint_test prt_dist prt_mesh)
prt_add_test(dist/mpi_launch_test prt_dist)
prt_add_test(dist/compress_fingerprint_test prt_dist)
prt_add_test(dist/test_failure_test prt_dist)
if(PRT_MPI)
  # One ctest entry dist.mpi_JOB.CASE per case of tests/dist/mpi_JOB_test.py (-B: its import of
  # mpi_job.py writes no bytecode into the source tree).
  foreach(job_cases "bake;diffuse;glossy;throw;kill;options;mesh;disk"
                    "compress;diffuse;glossy;throw;kill;options;input;disk")
    list(POP_FRONT job_cases job)
    foreach(case ${job_cases})
      add_test(NAME dist.mpi_${job}.${case}
        COMMAND ${PRT_PYTHON3} -B ${CMAKE_CURRENT_SOURCE_DIR}/dist/mpi_${job}_test.py
          ${MPIEXEC_EXECUTABLE} $<TARGET_FILE:prt> ${CMAKE_CURRENT_BINARY_DIR}/tmp ${case})
      set_tests_properties(dist.mpi_${job}.${case} PROPERTIES TIMEOUT 300)
      # Sanitizer build: Open MPI's runtime keeps its allocations to the end of the process, as
      # Mesa's GL driver does (above); leak detection off, address and undefined-behaviour
      # checks on.
      if(PRT_SANITIZE)
        set_tests_properties(dist.mpi_${job}.${case} PROPERTIES
          ENVIRONMENT_MODIFICATION "ASAN_OPTIONS=set:detect_leaks=0")
      endif()
    endforeach()
  endforeach()
  message(STATUS "tests/dist: the mpirun tests (dist.mpi_bake.*, dist.mpi_compress.*) are "
    "registered")
else()
  message(STATUS "tests/dist: PRT_MPI off, the mpirun tests (dist.mpi_bake.*, "
    "dist.mpi_compress.*) are not registered")
endif()

# The readers under fuzzing: libFuzzer targets with PRT_FUZZ, else a replay of their corpus
add_subdirectory(fuzz)

# The installed package (cmake/install.cmake): install into a scratch prefix, build a consumer
# against it, run it. Not in sanitizer or fuzzing builds, whose libraries need their runtime's
# link flags in the consumer too; the release run covers it.
if(NOT PRT_SANITIZE AND NOT PRT_FUZZ)
  add_test(NAME Install.ConsumerBuildsAgainstTheInstalledPackage
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/run_consumer.sh ${PROJECT_BINARY_DIR}
            ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/tmp/install_test)
  set_tests_properties(Install.ConsumerBuildsAgainstTheInstalledPackage PROPERTIES
    ENVIRONMENT "POCL_DEVICES=pthread")
endif()

# The Python module (python/, docs/python.md): one ctest entry per pytest file, run by the
# interpreter the module was built for, with PYTHONPATH at the built module and PRT_EXE at the
# command line (the tests compare their bakes with its files). A module that does not import
# fails the run (tests/python/conftest.py imports it unguarded).
if(PRT_BUILD_PYTHON)
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp/python)
  file(GLOB python_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/test_*.py)
  foreach(test_file ${python_tests})
    get_filename_component(name ${test_file} NAME_WE)
    add_test(NAME python.${name}
      COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
        --basetemp=${CMAKE_CURRENT_BINARY_DIR}/tmp/python/${name} ${test_file})
    set_tests_properties(python.${name} PROPERTIES
      ENVIRONMENT "PYTHONPATH=$<TARGET_FILE_DIR:prt_python>;PRT_EXE=$<TARGET_FILE:prt>")
  endforeach()
endif()

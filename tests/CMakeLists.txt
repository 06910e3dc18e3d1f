# One GoogleTest executable per concept, named after the file it tests (sh.cpp -> sh_test.cpp).
# Every test case is registered with ctest individually (gtest_discover_tests).
include(GoogleTest)

function(prt_add_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE prt_warnings GTest::gtest GTest::gtest_main ${ARGN})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "PRT_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp")
endfunction()

file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)

# Math core
prt_add_test(quadrature_test prt_core)
prt_add_test(sh_test prt_core)
prt_add_test(sh_rotation_test prt_core)
prt_add_test(sh_projection_test prt_core)
prt_add_test(hemisphere_gram_test prt_core)

prt_add_test(sampling_test prt_core)
prt_add_test(brdf_test prt_core)
prt_add_test(brdf_sampling_test prt_core)
prt_add_test(exit_kernel_test prt_core)
prt_add_test(env_distribution_test prt_core)
prt_add_test(cpca_test prt_core)

# Image files
prt_add_test(image_io_test prt_io OpenEXR::OpenEXR)
prt_add_test(bake_file_test prt_io)
prt_add_test(npy_test prt_io)
prt_add_test(cpca_file_test prt_io)
prt_add_test(plot_test prt_io)

# Mesh pipeline
prt_add_test(mesh_io_test prt_mesh)
prt_add_test(mesh_validate_test prt_mesh)
prt_add_test(mesh_frames_test prt_mesh)
prt_add_test(mesh_subdivide_test prt_mesh)
prt_add_test(mesh_gen_test prt_mesh)
prt_add_test(mesh_convexity_test prt_mesh)

# OpenCL (PoCL in CI: a missing device is a failure, never a skip)
prt_add_test(cl_runtime_test prt_cl)
prt_add_test(sh_kernel_test prt_cl)
prt_add_test(transfer_kernels_test prt_cl prt_rays)

# Rays and the bake
prt_add_test(ray_caster_test prt_rays prt_mesh)
prt_add_test(bake_test prt_bake)
prt_add_test(reference_test prt_bake prt_mesh)
prt_add_test(bake_auto_test prt_auto prt_mesh)
prt_add_test(compress_auto_test prt_auto)
prt_add_test(truncation_probe_test prt_auto prt_mesh)

# OpenGL (Xvfb + Mesa in CI: a missing display is a failure, never a skip)
prt_add_test(gl_context_test prt_render)
prt_add_test(shading_test prt_render)
prt_add_test(lobe_test prt_render)
prt_add_test(gl_renderer_test prt_render)
prt_add_test(environment_test prt_render)
prt_add_test(tonemap_test prt_render)
prt_add_test(false_colour_test prt_render)
prt_add_test(display_test prt_render)
prt_add_test(scene_test prt_render prt_mesh prt_bake)

# The command line, end to end
prt_add_test(cli_test prt_io prt_mesh prt_render nlohmann_json::nlohmann_json)
target_compile_definitions(cli_test PRIVATE PRT_EXE="$<TARGET_FILE:prt>")
add_dependencies(cli_test prt)

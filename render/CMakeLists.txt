# render/: the renderer in two libraries. cpu/ has no GL: the shading formulas (the GLSL's CPU
# twins), the lobe, false colour and tone mapping. gl/ has the GLFW/OpenGL 3.3 context, the
# renderer, the display and the scene. Neither links Embree or OpenCL (the viewer reads only
# compressed files).
add_library(prt_render_cpu STATIC
  cpu/shading.cpp
  cpu/lobe.cpp
  cpu/tonemap.cpp
  cpu/false_colour.cpp
)
target_link_libraries(prt_render_cpu PUBLIC prt_core prt_io prt_lighting
  PRIVATE prt_warnings PkgConfig::STB Threads::Threads)

# The GLSL sources, embedded at build time into one header (prt::gl::shaders::kTransferVert,
# ...; render/gl/shaders/embed_shaders.cmake); editing a .glsl file rebuilds the embedding.
set(PRT_SHADER_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/gl/shaders/transfer.vert.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/gl/shaders/radiance.frag.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/gl/shaders/colour.vert.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/gl/shaders/full_screen.vert.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/gl/shaders/background.frag.glsl
  ${CMAKE_CURRENT_SOURCE_DIR}/gl/shaders/present.frag.glsl
)
set(PRT_SHADER_EMBED ${PROJECT_BINARY_DIR}/generated/render/gl/shaders/shaders.h)
add_custom_command(
  OUTPUT ${PRT_SHADER_EMBED}
  COMMAND ${CMAKE_COMMAND} -DOUT=${PRT_SHADER_EMBED} "-DSOURCES=${PRT_SHADER_SOURCES}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/gl/shaders/embed_shaders.cmake
  DEPENDS ${PRT_SHADER_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/gl/shaders/embed_shaders.cmake
  COMMENT "Embedding GLSL shaders"
  VERBATIM)

add_library(prt_render_gl STATIC
  gl/gl_context.cpp
  gl/framebuffer.cpp
  gl/gl_program.cpp
  gl/sh_glsl.cpp
  gl/gl_renderer.cpp
  gl/display.cpp
  gl/scene.cpp
  ${PRT_SHADER_EMBED}
)
target_include_directories(prt_render_gl PRIVATE ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(prt_render_gl PUBLIC prt_render_cpu prt_lighting PkgConfig::EPOXY
  PRIVATE prt_warnings glfw PkgConfig::STB Threads::Threads nlohmann_json::nlohmann_json)

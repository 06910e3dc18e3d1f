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

add_library(prt_render_gl STATIC
  gl/gl_context.cpp
  gl/framebuffer.cpp
  gl/gl_renderer.cpp
  gl/display.cpp
  gl/scene.cpp
)
target_link_libraries(prt_render_gl PUBLIC prt_render_cpu prt_lighting PkgConfig::EPOXY
  PRIVATE prt_warnings glfw PkgConfig::STB Threads::Threads nlohmann_json::nlohmann_json)

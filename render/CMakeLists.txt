# render/: the GLFW window layer and the OpenGL 3.3 renderer. Links the math core and image
# I/O only: never Embree or OpenCL (the viewer reads only compressed files).
add_library(prt_render STATIC
  gl_context.cpp
  shading.cpp
  lobe.cpp
  environment.cpp
  tonemap.cpp
  false_colour.cpp
  gl_renderer.cpp
  display.cpp
  scene.cpp
)
target_link_libraries(prt_render PUBLIC prt_core prt_io PkgConfig::EPOXY
  PRIVATE prt_warnings glfw PkgConfig::STB Threads::Threads nlohmann_json::nlohmann_json)

# The bake (direct and bounce passes over the devices) and the independent reference integrator.
add_library(prt_bake STATIC
  bake.cpp
  bake_share.cpp
  subsurface.cpp
  reference.cpp
  pifu.cpp
)
target_link_libraries(prt_bake PUBLIC prt_core prt_io prt_mesh prt_rays prt_cl prt_lighting
  PRIVATE prt_warnings Threads::Threads)

# Ray casting with Embree 3: closest hits, occlusion, the robust ray origin.
add_library(prt_rays STATIC
  ray_caster.cpp
)
target_link_libraries(prt_rays PUBLIC prt_core prt_mesh PRIVATE prt_warnings embree Threads::Threads)

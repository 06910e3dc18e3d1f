# Lighting: environment maps and the built-in sky as functions and as SH lighting, the up-axis
# rotation, the maps' importance distributions.
add_library(prt_lighting STATIC
  lighting.cpp
  env_distribution.cpp
  environment.cpp
)
target_link_libraries(prt_lighting PUBLIC prt_core prt_io PRIVATE prt_warnings)

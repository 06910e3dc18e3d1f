# The pipeline above one bake: the --auto planners, the truncation probe, compression to a
# target, the error measurement of a compressed file, the footprint check before
# a long job.
add_library(prt_pipeline STATIC
  bake_auto.cpp
  compress_auto.cpp
  truncation_probe.cpp
  measure.cpp
  orientation.cpp
  footprint.cpp
)
target_link_libraries(prt_pipeline PUBLIC prt_bake prt_lighting prt_render_cpu
  PRIVATE prt_warnings Threads::Threads)

# The bake and the compression shared between processes (docs/scale.md, Distributed bake,
# Distributed compression): the fingerprints the ranks compare and the launcher's detection,
# always; the MPI layer (mpi_*.cpp) when PRT_MPI is on.
add_library(prt_dist STATIC
  bake_fingerprint.cpp
  compress_fingerprint.cpp
  mpi_launch.cpp
  test_failure.cpp
)
target_link_libraries(prt_dist PUBLIC prt_bake PRIVATE prt_warnings)
if(PRT_MPI)
  target_sources(prt_dist PRIVATE
    mpi_session.cpp
    mpi_job_check.cpp
    mpi_bake_share.cpp
    mpi_bake_job.cpp
    mpi_cpca_share.cpp
  )
  # The MPI C API (Open MPI's C++ bindings are deprecated and not used).
  target_link_libraries(prt_dist PUBLIC MPI::MPI_C PRIVATE nlohmann_json::nlohmann_json)
  target_compile_definitions(prt_dist PUBLIC PRT_HAVE_MPI=1 OMPI_SKIP_MPICXX=1
    MPICH_SKIP_MPICXX=1)
endif()

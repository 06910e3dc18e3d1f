# Clustered PCA (Sloan et al. 2003, section 4): VQ, static and iterative CPCA, adaptive n'.
add_library(prt_cpca STATIC
  cpca.cpp
  cpca_gemm.cpp
  cpca_share.cpp
  cpca_bound.cpp
  cpca_neighbours.cpp
  cpca_refit.cpp
  cpca_eigen.cpp
  coherence.cpp
  supercluster.cpp
)
target_link_libraries(prt_cpca PUBLIC prt_core PRIVATE prt_warnings Threads::Threads)

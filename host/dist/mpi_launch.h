// Whether this process was started by an MPI launcher (mpirun, mpiexec, srun with PMI/PMIx),
// told from the environment the launcher sets: OMPI_COMM_WORLD_SIZE (Open MPI), PMIX_RANK
// (PMIx), PMI_RANK or PMI_SIZE (MPICH's Hydra, Slurm's PMI). Needs no MPI library: a `prt`
// built without MPI uses it to refuse a distributed run instead of baking everything once per
// rank. A process started without a launcher never initialises MPI (host/dist/mpi_session.h),
// so the plain `prt` runs where no MPI runtime is installed or configured.
#pragma once

namespace prt::dist {

bool launched_by_mpi();

}  // namespace prt::dist

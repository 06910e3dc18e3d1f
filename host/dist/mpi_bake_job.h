// What a shared bake's ranks do together besides the passes (host/dist/mpi_bake_share.h): the
// check that they bake the same thing, and the statistics of the whole job.
#pragma once

#include <cstdint>

#include "host/bake/bake.h"
#include "host/dist/mpi_job_check.h"
#include "host/dist/mpi_session.h"

namespace prt::dist {

// Collective: every rank's fingerprints (host/dist/bake_fingerprint.h) against rank 0's
// (check_same_job); throws JobMismatch on every rank when any differs, naming the ranks (up to
// 8) and whether their options or their mesh differ.
void check_same_bake(const MpiSession& session, std::uint64_t options_fingerprint,
                     std::uint64_t mesh_fingerprint);

// Collective: the job's statistics on rank 0 (the other ranks' stats are left as they are):
// rays and thread times summed, the wall times the longest rank's, vertices the mesh's, and
// one device entry per rank and device, named "rank R: NAME".
void reduce_bake_stats(const MpiSession& session, BakeStats& stats);

}  // namespace prt::dist

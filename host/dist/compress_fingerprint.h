// Fingerprints of what a shared compression's processes must agree on: the options and the
// bake file read (host/dist/fnv1a.h, compared as the bake's are: host/dist/mpi_job_check.h),
// so that ranks started with other options or another input stop before compressing.
// A field added to cpca::Options or CompressJobOptions must be added here
// (tests/dist/compress_fingerprint_test.cpp changes each one).
#pragma once

#include <cstdint>
#include <string>

#include "host/cpca/cpca.h"
#include "host/io/bake_file.h"

namespace prt::dist {

// The options of `prt compress` that shape its file besides cpca::Options.
struct CompressJobOptions {
  bool keep_uncompressed = false;
  double coherence = 0;
  std::string per_draw;  // --max-clusters-per-draw as given
};

// Every cpca::Options field but threads (the model does not depend on it), and every
// CompressJobOptions field.
std::uint64_t compress_options_fingerprint(const cpca::Options& options,
                                           const CompressJobOptions& job);

// Every header field, the mesh (as mesh_fingerprint, and the per-vertex albedo) and the transfer.
std::uint64_t bake_file_fingerprint(const BakeFile& bake);

}  // namespace prt::dist

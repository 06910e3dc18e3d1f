// Fingerprints of what a shared bake's processes must agree on: the bake options and the mesh
// as baked. Under mpirun every rank computes both and rank 0's are compared with the others'
// (host/dist/mpi_bake_job.h), so that ranks started with different options or input files stop
// before baking instead of writing a mixture.
//
// 64-bit FNV-1a over every field's bytes, in a fixed order, each field tagged with its name;
// equal inputs give equal fingerprints on every machine of one byte order, and a change to any
// field changes the fingerprint (up to hash collisions). A field added to BakeOptions must be
// added to bake_options_fingerprint (tests/dist/bake_fingerprint_test.cpp changes each one).
#pragma once

#include <cstdint>

#include "host/bake/bake.h"
#include "host/mesh/mesh.h"

namespace prt::dist {

// Every BakeOptions field, the material's medium and the per-vertex ray counts included.
std::uint64_t bake_options_fingerprint(const BakeOptions& options);

// Positions, triangles and, when present, normals, tangents and bitangents.
std::uint64_t mesh_fingerprint(const Mesh& mesh);

}  // namespace prt::dist

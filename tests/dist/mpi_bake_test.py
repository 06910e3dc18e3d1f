#!/usr/bin/env python3
"""The distributed bake end to end (docs/scale.md, Distributed bake): `mpirun -n 2 prt bake`
against the single-process `prt bake`, and the ways a job fails.

Usage: mpi_bake_test.py MPIEXEC PRT_EXE TMP_DIR CASE   (registered in tests/CMakeLists.txt,
one ctest entry per CASE, each with a TIMEOUT; every mpirun here also has its own timeout, after
which its process group is killed, so no test leaves ranks behind: mpi_job.py).

Cases:
  diffuse  diffuse transfer with 1 bounce, -n 2 (and -n 1) byte for byte the single-process file
  glossy   exit matrices (Phong) with 1 bounce, and 3 ranks with per-vertex ray counts
  throw    rank 1 throws after 2 batches (PRT_TEST_FAIL_RANK): the job stops, names rank 1
  kill     rank 1 is killed (SIGKILL) after 2 batches: the job stops, names rank 1
  options  rank 1 has other options (an MPMD line): refused before baking
  mesh     rank 1 reads another mesh: refused before baking
  disk     rank 0's disk is full (a file size limit): the job stops
Every failure leaves the old file at the output path untouched and no temporary beside it.
"""
import json
import os
import sys

from mpi_job import ENV, MPI_FLAGS, Job

MPIEXEC, PRT, TMP_ROOT, CASE = sys.argv[1:5]
JOB = Job(os.path.join(TMP_ROOT, "mpi_bake_" + CASE), CASE)
TMP = JOB.tmp
check, ok, read = JOB.check, JOB.ok, JOB.read
MPI = [MPIEXEC] + MPI_FLAGS


def mesh(kind, name, vertices=None):
    coarse = "coarse_" + name if vertices else name
    ok([PRT, "mesh", "generate", kind, "-o", coarse])
    if vertices:
        ok([PRT, "mesh", "subdivide", coarse, "-o", name, "--to", str(vertices)])


def same_as_single(name, bake_args, ranks, extra_mpi=()):
    """The file of `mpirun -n RANKS prt bake` equals the single-process one, and every rank
    baked some of it."""
    single = "single_" + name
    ok([PRT, "bake", *bake_args, "-o", single, "-q"])
    for n in ranks:
        shared = "shared%d_%s" % (n, name)
        summary = json.loads(ok(MPI + list(extra_mpi) +
                                ["-n", str(n), PRT, "bake", *bake_args, "-o", shared, "--json"]))
        check(read(shared) == read(single),
              "%s: -n %d differs from the single-process file" % (name, n))
        per_rank = [d for d in summary["devices"]]
        check(len(per_rank) == n, "%s: %d device entries for %d ranks" % (name, len(per_rank), n))
        for r in range(n):
            took = sum(d["batches"] for d in per_rank if d["name"].startswith("rank %d:" % r))
            check(took > 0, "%s: -n %d: rank %d baked no batch" % (name, n, r))


def fails_cleanly(args, expect_in_stderr, env=None):
    JOB.fails_cleanly("out.prtb", args, expect_in_stderr, env)


# A torus (concave: its bounces reach other vertices) of 8192 vertices: 128 batches a pass.
mesh("torus", "torus.obj", 8000)
BAKE = ["torus.obj", "--rays", "32"]
GLOSSY = ["torus.obj", "--rays", "16", "--kind", "exit", "--material", "phong:8",
          "--order", "4"]
FAIL_ENV = dict(ENV, PRT_TEST_FAIL_RANK="1", PRT_TEST_FAIL_AFTER_BATCHES="2")
FAIL_VARS = ["-x", "PRT_TEST_FAIL_RANK", "-x", "PRT_TEST_FAIL_AFTER_BATCHES", "-x",
             "PRT_TEST_FAIL_MODE"]

if CASE == "diffuse":
    same_as_single("diffuse.prtb", BAKE + ["--bounces", "1"], [2, 1])
elif CASE == "glossy":
    same_as_single("glossy.prtb", GLOSSY + ["--bounces", "1"], [2])
    # Three ray levels (three ranges a pass), three ranks.
    with open(os.path.join(TMP, "rays.txt"), "w") as f:
        f.write("".join("%d\n" % (8 << (v % 3)) for v in range(8192)))
    same_as_single("levels.prtb", ["torus.obj", "--vertex-rays", "rays.txt", "--kind", "exit",
                                   "--material", "phong:8", "--order", "3"], [3])
elif CASE == "throw":
    fails_cleanly(MPI + FAIL_VARS + ["-n", "2", PRT, "bake", *BAKE, "--bounces", "1", "-o",
                                     "out.prtb", "-q"],
                  ["rank 1 of 2", "fails on purpose"], dict(FAIL_ENV, PRT_TEST_FAIL_MODE="throw"))
elif CASE == "kill":
    fails_cleanly(MPI + FAIL_VARS + ["-n", "2", PRT, "bake", *BAKE, "--bounces", "1", "-o",
                                     "out.prtb", "-q"],
                  ["rank 1", "signal 9"], dict(FAIL_ENV, PRT_TEST_FAIL_MODE="kill"))
elif CASE == "options":
    fails_cleanly(MPI + ["-n", "1", PRT, "bake", *BAKE, "-o", "out.prtb", "-q", ":",
                         "-n", "1", PRT, "bake", *BAKE, "--seed", "2", "-o", "out.prtb", "-q"],
                  ["rank 1 (1 of them) got other bake options than rank 0"])
elif CASE == "mesh":
    mesh("sphere", "sphere.obj")
    fails_cleanly(MPI + ["-n", "1", PRT, "bake", *BAKE, "-o", "out.prtb", "-q", ":",
                         "-n", "1", PRT, "bake", "sphere.obj", "--rays", "32", "-o",
                         "out.prtb", "-q"],
                  ["rank 1 (1 of them) read another mesh than rank 0"])
elif CASE == "disk":
    # Rank 0 writes through a file size limit (SIGXFSZ ignored, so the write fails with
    # EFBIG as on a full disk) of 8 MiB (in 512-byte blocks): above what MPI's shared memory
    # and PoCL's kernel cache write, below the glossy file (8192 x 16 x 16 floats, 8.4 MB).
    limit = 8 << 11
    fails_cleanly(MPI + ["-n", "1", "sh", "-c",
                         "trap '' XFSZ; ulimit -f %d; exec \"$0\" \"$@\"" % limit, PRT, "bake",
                         *GLOSSY, "-o", "out.prtb", "-q", ":",
                         "-n", "1", PRT, "bake", *GLOSSY, "-o", "out.prtb", "-q"],
                  ["rank 0 of 2", "out.prtb: cannot write"])
else:
    raise SystemExit("unknown case " + CASE)

JOB.finish("mpi_bake_test")

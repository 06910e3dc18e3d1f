#!/usr/bin/env python3
"""The distributed compression end to end (docs/scale.md, Distributed compression):
`mpirun -n N prt compress` against the single-process `prt compress`, and the ways a job fails.

Usage: mpi_compress_test.py MPIEXEC PRT_EXE TMP_DIR CASE   (registered in tests/CMakeLists.txt,
one ctest entry per CASE, each with a TIMEOUT; every mpirun here also has its own timeout, after
which its process group is killed, so no test leaves ranks behind: mpi_job.py).

Cases:
  diffuse  a diffuse bake: -n 1, 2, 3 give the single-process file (full search, uniform n';
           exact-bound search, adaptive n'; candidate search with 40 clusters)
  glossy   an exit-matrix (Phong) bake: -n 2, 3 likewise, and static CPCA with a target error
  throw    rank 1 throws at its 4th exchange (PRT_TEST_FAIL_RANK): the job stops, names rank 1
  kill     rank 1 is killed (SIGKILL) at its 4th exchange: the job stops, names rank 1
  options  rank 1 has other options (an MPMD line): refused before compressing
  input    rank 1 reads another bake file: refused before compressing
  disk     rank 0's disk is full (a file size limit): the job stops
Every failure leaves the old file at the output path untouched and no temporary beside it.
The files are compared byte for byte but for the header's seconds field (the run's time) and
the header CRC that covers it.
"""
import os
import sys

from mpi_job import ENV, MPI_FLAGS, Job

MPIEXEC, PRT, TMP_ROOT, CASE = sys.argv[1:5]
JOB = Job(os.path.join(TMP_ROOT, "mpi_compress_" + CASE), CASE)
check, ok, read = JOB.check, JOB.ok, JOB.read
MPI = [MPIEXEC] + MPI_FLAGS
# The .cpca header (docs/file-formats.md): a 16-byte prefix whose bytes 12..15 hold the header
# section's size H, the float64 seconds 48 bytes into the section, the header CRC after it.
PREFIX_BYTES, SECONDS_AT = 16, 16 + 48


def timeless(data):
    """A .cpca file's bytes with the seconds field and the header CRC zeroed."""
    h = int.from_bytes(data[12:16], "little")
    b = bytearray(data)
    b[SECONDS_AT:SECONDS_AT + 8] = bytes(8)
    b[PREFIX_BYTES + h:PREFIX_BYTES + h + 4] = bytes(4)
    return bytes(b)


def bake(name, args, vertices=8000):
    ok([PRT, "mesh", "generate", "torus", "-o", "coarse.obj"])
    ok([PRT, "mesh", "subdivide", "coarse.obj", "-o", "torus.obj", "--to", str(vertices)])
    ok([PRT, "bake", "torus.obj", *args, "-o", name, "-q"])


def same_as_single(bake_file, args, ranks):
    """The file of `mpirun -n RANKS prt compress` equals the single-process one."""
    single = "single.cpca"
    ok([PRT, "compress", bake_file, *args, "-o", single, "-q"])
    for n in ranks:
        shared = "shared%d.cpca" % n
        ok(MPI + ["-n", str(n), PRT, "compress", bake_file, *args, "-o", shared, "-q"])
        check(timeless(read(shared)) == timeless(read(single)),
              "%s %s: -n %d differs from the single-process file" % (bake_file, args, n))
        # The file is valid (prt info checks both CRCs).
        ok([PRT, "info", shared])


def fails_cleanly(args, expect_in_stderr, env=None):
    JOB.fails_cleanly("out.cpca", args, expect_in_stderr, env)


UNIFORM = ["--clusters", "24", "--pca", "4", "--search", "full", "--threads", "2"]
ADAPTIVE = ["--clusters", "24", "--pca", "3", "--search", "exact-bound", "--adaptive",
            "--threads", "2"]
# More clusters than the candidate search's lists hold (32), so that its lists and warm refit
# run.
LISTED = ["--clusters", "40", "--pca", "4", "--search", "candidates", "--threads", "2"]
FAILING = ["-n", "2", PRT, "compress", "diffuse.prtb", *UNIFORM, "-o", "out.cpca", "-q"]
FAIL_ENV = dict(ENV, PRT_TEST_FAIL_RANK="1", PRT_TEST_FAIL_AFTER_EXCHANGES="3")
FAIL_VARS = ["-x", "PRT_TEST_FAIL_RANK", "-x", "PRT_TEST_FAIL_AFTER_EXCHANGES", "-x",
             "PRT_TEST_FAIL_MODE"]

if CASE == "diffuse":
    bake("diffuse.prtb", ["--rays", "32", "--order", "5"])
    same_as_single("diffuse.prtb", UNIFORM, [1, 2, 3])
    same_as_single("diffuse.prtb", ADAPTIVE, [2, 3])
    same_as_single("diffuse.prtb", LISTED, [2, 3])
elif CASE == "glossy":
    bake("glossy.prtb", ["--rays", "16", "--kind", "exit", "--material", "phong:8",
                         "--order", "4"])
    same_as_single("glossy.prtb", ["--clusters", "20", "--pca", "4", "--search", "exact-bound",
                                   "--threads", "2"], [2, 3])
    same_as_single("glossy.prtb", LISTED, [2])
    same_as_single("glossy.prtb", ["--clusters", "20", "--pca", "2", "--search", "full",
                                   "--adaptive", "--pca-max", "6", "--threads", "2"], [3])
    same_as_single("glossy.prtb", ["--clusters", "16", "--pca", "4", "--method", "static",
                                   "--adaptive", "--target-error", "0.05", "--threads", "2"],
                   [2])
elif CASE in ("throw", "kill"):
    bake("diffuse.prtb", ["--rays", "16", "--order", "4"])
    fails_cleanly(MPI + FAIL_VARS + FAILING,
                  ["rank 1 of 2", "fails on purpose after 3 exchanges"] if CASE == "throw"
                  else ["rank 1", "signal 9"],
                  dict(FAIL_ENV, PRT_TEST_FAIL_MODE=CASE))
elif CASE == "options":
    bake("diffuse.prtb", ["--rays", "16", "--order", "4"])
    fails_cleanly(MPI + ["-n", "1", PRT, "compress", "diffuse.prtb", *UNIFORM, "-o", "out.cpca",
                         "-q", ":", "-n", "1", PRT, "compress", "diffuse.prtb", *UNIFORM,
                         "--seed", "2", "-o", "out.cpca", "-q"],
                  ["rank 1 (1 of them) got other compress options than rank 0"])
elif CASE == "input":
    bake("diffuse.prtb", ["--rays", "16", "--order", "4"])
    ok([PRT, "bake", "torus.obj", "--rays", "16", "--order", "4", "--seed", "7", "-o",
        "other.prtb", "-q"])
    fails_cleanly(MPI + ["-n", "1", PRT, "compress", "diffuse.prtb", *UNIFORM, "-o", "out.cpca",
                         "-q", ":", "-n", "1", PRT, "compress", "other.prtb", *UNIFORM, "-o",
                         "out.cpca", "-q"],
                  ["rank 1 (1 of them) read another bake file than rank 0"])
elif CASE == "disk":
    # Rank 0 writes through a file size limit of 8 MiB (SIGXFSZ ignored, so the write fails
    # with EFBIG as on a full disk): above what MPI's shared memory writes, below the file with
    # its uncompressed transfer (8192 x 16 x 16 floats and more).
    bake("glossy.prtb", ["--rays", "8", "--kind", "exit", "--material", "phong:8",
                         "--order", "4"], 8000)
    limit = 8 << 11
    args = ["glossy.prtb", "--clusters", "16", "--pca", "2", "--keep-uncompressed", "-o",
            "out.cpca", "-q"]
    fails_cleanly(MPI + ["-n", "1", "sh", "-c",
                         "trap '' XFSZ; ulimit -f %d; exec \"$0\" \"$@\"" % limit, PRT,
                         "compress", *args, ":", "-n", "1", PRT, "compress", *args],
                  ["rank 0 of 2", "out.cpca: cannot write"])
else:
    raise SystemExit("unknown case " + CASE)

JOB.finish("mpi_compress_test")

"""What the mpirun tests share (mpi_bake_test.py, mpi_compress_test.py): running a command or
an mpirun job with a timeout that kills its process group, so that no test leaves ranks behind,
and the checks of a job that must fail cleanly."""
import os
import signal
import subprocess

# Seconds one prt or mpirun may take: the cases run for a few seconds each.
RUN_TIMEOUT = 120
# The old file at the output path that every failure must leave as it was.
OLD_BYTES = b"the previous file\n"

# --oversubscribe: more ranks than cores; as root (CI), Open MPI wants --allow-run-as-root.
MPI_FLAGS = ["--oversubscribe"] + (["--allow-run-as-root"] if os.geteuid() == 0 else [])
# Open MPI's shared-memory transport copies large messages between processes with
# process_vm_readv (CMA), which a container without ptrace rights refuses ("Read -1, expected
# ..."): the tests use its copy-in, copy-out path instead, which works everywhere.
ENV = dict(os.environ, POCL_DEVICES="pthread", OMPI_MCA_btl_vader_single_copy_mechanism="none")


class Job:
    """One test case's directory (emptied first) and its failed checks."""

    def __init__(self, tmp, case):
        self.tmp, self.case, self.failures = tmp, case, []
        os.makedirs(tmp, exist_ok=True)
        for f in os.listdir(tmp):
            os.remove(os.path.join(tmp, f))

    def check(self, cond, what):
        if not cond:
            self.failures.append(what)
            print("FAIL:", what)

    def run(self, args, env=None):
        """Runs a command in its own process group; kills the group after RUN_TIMEOUT."""
        p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=env or ENV, cwd=self.tmp, start_new_session=True)
        try:
            out, err = p.communicate(timeout=RUN_TIMEOUT)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            out, err = p.communicate()
            raise SystemExit("timed out (ranks left hanging?): %s\n%s" % (" ".join(args), err))
        return p.returncode, out, err

    def ok(self, args, env=None):
        rc, out, err = self.run(args, env)
        if rc != 0:
            raise SystemExit("failed (%d): %s\n%s" % (rc, " ".join(args), err))
        return out

    def read(self, name):
        with open(os.path.join(self.tmp, name), "rb") as f:
            return f.read()

    def fails_cleanly(self, output, args, expect_in_stderr, env=None):
        """The job stops (non-zero), says `expect_in_stderr`, and leaves the old file at
        `output` and no temporary beside it."""
        with open(os.path.join(self.tmp, output), "wb") as f:
            f.write(OLD_BYTES)
        rc, _, err = self.run(args, env)
        self.check(rc != 0, "%s: exit status 0" % self.case)
        for text in expect_in_stderr:
            self.check(text in err, "%s: stderr lacks %r:\n%s" % (self.case, text, err))
        self.check(self.read(output) == OLD_BYTES, "%s: the old output file changed" % self.case)
        left = [f for f in os.listdir(self.tmp) if f.startswith("." + output + ".tmp")]
        self.check(not left, "%s: temporaries left: %s" % (self.case, left))

    def finish(self, name):
        if self.failures:
            raise SystemExit("%d check(s) failed" % len(self.failures))
        print("%s %s: passed" % (name, self.case))

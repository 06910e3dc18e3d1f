#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test with ctest, twice:
#  1. the release build (./build, gcc): the whole suite;
#  2. the sanitizer build (./build-asan, clang, ASan + UBSan): the same suite under the
#     sanitizers, and each fuzz target for PRT_FUZZ_SECONDS (default 30) from its corpus.
# PRT_SKIP_SANITIZERS=1 runs only the first. Arguments are passed to both ctest runs.
# OpenCL tests run on PoCL; GL tests need a display: without one, each run has a private Xvfb
# server.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh

suite() {
  local dir=$1
  shift
  if [ -z "${DISPLAY:-}" ]; then
    # -noreset: by default the X server resets when its last client disconnects, and a GL test
    # that connects during the reset fails with "Failed to open display" (seen with ctest -j2:
    # one test's window closing while another opens).
    (cd "$dir" && xvfb-run -a -s "-screen 0 1280x1024x24 -noreset" \
      ctest --output-on-failure -LE timing -j"$(nproc)" "$@")
  else
    (cd "$dir" && ctest --output-on-failure -LE timing -j"$(nproc)" "$@")
  fi
}

scripts/build.sh
suite build "$@"
if [ "${PRT_SKIP_SANITIZERS:-0}" != 1 ]; then
  scripts/build-sanitize.sh
  source scripts/sanitize-env.sh
  suite build-asan "$@"
fi

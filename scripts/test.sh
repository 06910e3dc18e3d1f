#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test with ctest. OpenCL tests run on PoCL;
# GL tests need a display: without one, the suite runs under a private Xvfb server.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
cd build
if [ -z "${DISPLAY:-}" ]; then
  # -noreset: by default the X server resets when its last client disconnects, and a GL test
  # that connects during the reset fails with "Failed to open display" (seen with ctest -j2:
  # one test's window closing while another opens).
  exec xvfb-run -a -s "-screen 0 1280x1024x24 -noreset" ctest --output-on-failure -LE timing -j"$(nproc)" "$@"
fi
exec ctest --output-on-failure -LE timing -j"$(nproc)" "$@"

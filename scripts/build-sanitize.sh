#!/usr/bin/env bash
# Configures and builds the sanitizer build in ./build-asan: clang with AddressSanitizer and
# UndefinedBehaviorSanitizer over every target, and the libFuzzer targets of tests/fuzz
# (CMake options PRT_SANITIZE and PRT_FUZZ). Idempotent. The build runs the project's own
# binary (the generated meshes), so it needs the sanitizer settings of scripts/sanitize-env.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/sanitize-env.sh
BUILD_DIR=${BUILD_DIR:-build-asan}
JOBS=${JOBS:-$(nproc)}
CC=clang CXX=clang++ cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DPRT_SANITIZE=address,undefined -DPRT_FUZZ=ON \
  -DPRT_FUZZ_SECONDS="${PRT_FUZZ_SECONDS:-30}" >/dev/null
cmake --build "$BUILD_DIR" -j"$JOBS"

#!/usr/bin/env bash
# The installed-package test: `cmake --install BUILD --prefix TMP/prefix`, then configure, build
# and run tests/install's consumer against that prefix, and check the installed command and
# man page. Usage: run_consumer.sh BUILD_DIR SOURCE_DIR TMP_DIR
set -euo pipefail
build=$1 source=$2 tmp=$3
rm -rf "$tmp"
mkdir -p "$tmp"
cmake --install "$build" --prefix "$tmp/prefix" >"$tmp/install.log"
test -x "$tmp/prefix/bin/prt"
"$tmp/prefix/bin/prt" --version | grep -q "prt 0.1.0"
test -s "$tmp/prefix/share/man/man1/prt.1"
grep -q "precomputed radiance transfer" "$tmp/prefix/share/man/man1/prt.1"
cmake -S "$source/tests/install" -B "$tmp/consumer" -DCMAKE_PREFIX_PATH="$tmp/prefix" \
  -DCMAKE_BUILD_TYPE=Release >"$tmp/configure.log"
cmake --build "$tmp/consumer" -j2 >"$tmp/build.log"
"$tmp/consumer/consumer"

# Sourced by the sanitizer build and its test run: how the sanitizers report.
#  - LeakSanitizer skips only the third-party leaks listed (with reasons) in
#    tests/sanitizers/lsan.supp;
#  - UBSan prints a stack and stops at the first finding (the build also compiles with
#    -fno-sanitize-recover), so that the test fails.
_prt_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
export LSAN_OPTIONS="suppressions=${_prt_root}/tests/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1}"
unset _prt_root

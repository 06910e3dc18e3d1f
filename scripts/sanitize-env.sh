# Sourced by the sanitizer build and its test run: how the sanitizers report.
#  - LeakSanitizer skips only the third-party leaks listed (with reasons) in
#    tests/sanitizers/lsan.supp;
#  - intercept_tls_get_addr=0: the __tls_get_addr interceptor of clang 14's runtime (Debian
#    12; fixed after LLVM 16) can take a dynamic TLS block (PoCL's threads make them) for an
#    old glibc header, and the leak check's tracer then dies at exit ("Tracer caught signal
#    11") after the test passed; leaks are still reported with it off;
#  - UBSan prints a stack and stops at the first finding (the build also compiles with
#    -fno-sanitize-recover), so that the test fails.
_prt_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
export LSAN_OPTIONS="suppressions=${_prt_root}/tests/sanitizers/lsan.supp:print_suppressions=0:intercept_tls_get_addr=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1}:intercept_tls_get_addr=0"
unset _prt_root

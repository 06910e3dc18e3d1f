#include "host/dist/test_failure.h"

#include <csignal>
#include <cstdlib>
#include <exception>
#include <stdexcept>
#include <string>

#include "host/core/error.h"

namespace prt::dist {
namespace {

// An integer from the environment, or `fallback` when unset.
long env_integer(const char* name, long fallback) {
  const char* text = std::getenv(name);
  if (text == nullptr) return fallback;
  try {
    std::size_t used = 0;
    const long v = std::stol(text, &used);
    if (used == std::string(text).size()) return v;
  } catch (const std::exception&) {
  }
  throw InputError(name, std::string("'") + text + "' is not an integer");
}

}  // namespace

TestFailure::TestFailure(const char* count_variable, const char* steps) : steps_(steps) {
  rank_ = env_integer("PRT_TEST_FAIL_RANK", -1);
  after_ = env_integer(count_variable, 0);
  if (const char* mode = std::getenv("PRT_TEST_FAIL_MODE")) {
    const std::string m = mode;
    if (m != "throw" && m != "kill")
      throw InputError("PRT_TEST_FAIL_MODE", "'" + m + "' is not throw or kill");
    kill_ = m == "kill";
  }
}

void TestFailure::check(int rank, std::size_t done) const {
  if (rank != rank_ || static_cast<long>(done) < after_) return;
  if (kill_) std::raise(SIGKILL);
  throw std::runtime_error("PRT_TEST_FAIL_RANK: rank " + std::to_string(rank) +
                           " fails on purpose after " + std::to_string(done) + " " + steps_ +
                           " (a testing hook, host/dist/test_failure.h)");
}

}  // namespace prt::dist

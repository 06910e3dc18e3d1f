// The testing hook of the shared commands (tests/dist/ runs it; nothing reads these variables
// otherwise): with PRT_TEST_FAIL_RANK=R and the command's count variable (the bake's
// PRT_TEST_FAIL_AFTER_BATCHES, the compression's PRT_TEST_FAIL_AFTER_EXCHANGES) set to K in
// the environment, rank R fails when it starts its step K + 1: it throws
// (PRT_TEST_FAIL_MODE=throw, the default), or kills itself with SIGKILL (=kill) as a crashed or
// killed node would.
#pragma once

#include <cstddef>

namespace prt::dist {

class TestFailure {
 public:
  // Reads the variables; InputError naming one that is not an integer, or a mode that is not
  // throw or kill. `steps` names the counted steps in the message ("batches").
  TestFailure(const char* count_variable, const char* steps);
  // Rank `rank` starts a step after `done` steps: fails as above when it is the chosen one.
  void check(int rank, std::size_t done) const;

 private:
  const char* steps_;
  long rank_ = -1, after_ = 0;
  bool kill_ = false;
};

}  // namespace prt::dist

// The testing hook of the shared commands (host/dist/test_failure.h): the chosen rank throws at
// the chosen step and no other; bad variables are refused by name.
#include "host/dist/test_failure.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <stdexcept>
#include <string>

#include "host/core/error.h"

namespace {

using prt::InputError;
using prt::dist::TestFailure;

class TestFailureHook : public ::testing::Test {
 protected:
  void TearDown() override {
    for (const char* name : {"PRT_TEST_FAIL_RANK", "PRT_TEST_STEPS", "PRT_TEST_FAIL_MODE"})
      unsetenv(name);
  }
};

TEST_F(TestFailureHook, UnsetNeverFails) {
  const TestFailure hook("PRT_TEST_STEPS", "steps");
  for (int rank = 0; rank < 3; ++rank) EXPECT_NO_THROW(hook.check(rank, 100));
}

TEST_F(TestFailureHook, TheChosenRankThrowsAtTheChosenStep) {
  setenv("PRT_TEST_FAIL_RANK", "1", 1);
  setenv("PRT_TEST_STEPS", "3", 1);
  const TestFailure hook("PRT_TEST_STEPS", "steps");
  EXPECT_NO_THROW(hook.check(1, 2));
  EXPECT_NO_THROW(hook.check(0, 3));
  try {
    hook.check(1, 3);
    ADD_FAILURE() << "rank 1 did not fail after 3 steps";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("rank 1 fails on purpose after 3 steps"),
              std::string::npos)
        << e.what();
  }
}

TEST_F(TestFailureHook, BadVariablesAreRefusedByName) {
  setenv("PRT_TEST_STEPS", "2x", 1);
  try {
    TestFailure("PRT_TEST_STEPS", "steps");
    ADD_FAILURE() << "accepted '2x'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("PRT_TEST_STEPS"), std::string::npos) << e.what();
  }
  unsetenv("PRT_TEST_STEPS");
  setenv("PRT_TEST_FAIL_MODE", "explode", 1);
  EXPECT_THROW(TestFailure("PRT_TEST_STEPS", "steps"), InputError);
}

}  // namespace

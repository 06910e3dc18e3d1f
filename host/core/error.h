// Error tiers (after pbrt-v4):
//  - PRT_CHECK(cond): an internal invariant; failing it is a bug in this program.
//  - InputError: bad input from the user (a file, an option); the message names the file or
//    option and what is wrong, and is printed as is by the command line.
//  - Checked wrappers for GPU API calls live with their API (host/cl/cl_runtime.h: ClError).
#pragma once
#include <stdexcept>
#include <string>

namespace prt {

// Bad input: a malformed file, an impossible option. what() is "<subject>: <problem>".
class InputError : public std::runtime_error {
 public:
  InputError(const std::string& subject, const std::string& problem)
      : std::runtime_error(subject.empty() ? problem : subject + ": " + problem),
        subject_(subject),
        problem_(problem) {}
  const std::string& subject() const { return subject_; }
  const std::string& problem() const { return problem_; }

  // A bad value of a named parameter: `name` is the field of an options struct ("clusters",
  // "exit_order"), not a command-line flag; what() is "<name>: <problem>", and each front end
  // names its own spelling of it (host/cli/main.cpp: --exit-order).
  static InputError value(const std::string& name, const std::string& problem) {
    InputError e(name, problem);
    e.value_ = true;
    return e;
  }
  bool is_value() const { return value_; }

 private:
  std::string subject_, problem_;
  bool value_ = false;
};

// A broken internal invariant.
class InternalError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

}  // namespace prt

#define PRT_STRINGIFY_(x) #x
#define PRT_STRINGIFY(x) PRT_STRINGIFY_(x)
#define PRT_CHECK(cond)                                                                  \
  do {                                                                                   \
    if (!(cond))                                                                         \
      throw ::prt::InternalError(                                                        \
          std::string(__FILE__ ":" PRT_STRINGIFY(__LINE__) ": check failed: ") + #cond); \
  } while (0)

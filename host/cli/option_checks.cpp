#include "host/cli/option_checks.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <string>

namespace prt::cli {

std::string numeric_value_problem(const std::string& type, const std::string& value) {
  if (type != "INT" && type != "UINT" && type != "FLOAT") return "";
  const std::size_t first = value.find_first_not_of(" \t");
  if (first == std::string::npos) return "needs a number, got an empty value";
  if (type == "UINT" && value[first] == '-') return "must not be negative, got " + value;
  if (type == "FLOAT") {
    errno = 0;
    char* end = nullptr;
    const double x = std::strtod(value.c_str(), &end);
    // Only a value that reads as a number is judged here (CLI11 reports the others); an
    // overflow reads as infinity.
    if (end != value.c_str() && !std::isfinite(x)) return "must be a finite number, got " + value;
  }
  return "";
}

void check_numeric_options(CLI::App& app) {
  for (CLI::Option* opt : app.get_options()) {
    const std::string type = opt->get_type_name();
    if (type != "INT" && type != "UINT" && type != "FLOAT") continue;
    opt->check(CLI::Validator(
        [type](std::string& value) { return numeric_value_problem(type, value); }, ""));
  }
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; }))
    check_numeric_options(*sub);
}

}  // namespace prt::cli

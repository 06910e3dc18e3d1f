// Checks every numeric option of the command line gets, so that a value CLI11 would convert
// silently is refused with the option's name: an empty value (CLI11 reads it as 0), a negative
// value for an unsigned option (strtoull wraps -1 to 2^64 - 1), and a floating-point value that
// is not finite ("nan", "inf", 1e999).
#pragma once

#include <CLI/CLI.hpp>

namespace prt::cli {

// Adds the checks to every option of `app` and of its subcommands, at any depth, by the type
// CLI11 records for the option (INT, UINT, FLOAT). Call after every option is registered.
void check_numeric_options(CLI::App& app);

// The message for a value of an option of CLI11 type `type` ("INT", "UINT", "FLOAT"; other types
// accept everything), empty when the value is acceptable.
std::string numeric_value_problem(const std::string& type, const std::string& value);

}  // namespace prt::cli

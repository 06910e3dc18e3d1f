// Checks every numeric option of the command line gets, so that a value CLI11 would convert
// silently is refused with the option's name: an empty value (CLI11 reads it as 0), a negative
// value for an unsigned option (strtoull wraps -1 to 2^64 - 1), and a floating-point value that
// is not finite ("nan", "inf", 1e999).
#pragma once

#include <CLI/CLI.hpp>
#include <initializer_list>
#include <string>

namespace prt::cli {

// Adds the checks to every option of `app` and of its subcommands, at any depth, by the type
// CLI11 records for the option (INT, UINT, FLOAT). Call after every option is registered.
void check_numeric_options(CLI::App& app);

// The message for a value of an option of CLI11 type `type` ("INT", "UINT", "FLOAT"; other types
// accept everything), empty when the value is acceptable.
std::string numeric_value_problem(const std::string& type, const std::string& value);

// The extension of `path` in lower case, with the dot ("" when it has none).
std::string lower_extension(const std::string& path);

// Checks an output path before any work starts: its extension is one of `extensions` (lower
// case, with the dot; compared case-insensitively), it is not one of `inputs` (the same file by
// path or by identity), and its directory exists and is writable. InputError naming `option`
// for the extension and the input, and the path for the directory.
void check_output(const std::string& option, const std::string& path,
                  std::initializer_list<const char*> extensions,
                  std::initializer_list<std::string> inputs);

}  // namespace prt::cli

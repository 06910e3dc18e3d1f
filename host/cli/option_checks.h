// Checks every numeric option of the command line gets, so that a value CLI11 would convert
// silently is refused with the option's name: an empty value (CLI11 reads it as 0), a negative
// value for an unsigned option (strtoull wraps -1 to 2^64 - 1), and a floating-point value that
// is not finite ("nan", "inf", 1e999).
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <initializer_list>
#include <string>

#include "host/pipeline/footprint.h"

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

// A size in bytes, or with a K, M, G or T suffix (powers of 1024; "KiB", "kb" and "k" alike).
// InputError::value(option, ...) for anything else (a sign, a fraction, an unknown unit) and
// for a size past 2^64.
std::uint64_t parse_byte_size(const std::string& option, const std::string& text);

// Adds --memory-limit SIZE to `cmd` (parse_byte_size): the memory the command may use; 0 (the
// default) takes what the system reports.
void add_memory_limit_option(CLI::App* cmd, std::string& limit);

// Refuses, before it starts, a job whose footprint does not fit: its output the free space
// where `output` goes, its peak against `limit` when non-zero, else the system's available memory
// (host/pipeline/footprint.h check_footprint; the memory figure names --memory-limit).
// `limit` is --memory-limit's value (parse_byte_size).
void check_fits(const Footprint& footprint, const std::string& what, const std::string& output,
                std::uint64_t limit);

}  // namespace prt::cli

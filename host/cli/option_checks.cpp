#include "host/cli/option_checks.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <string>

#include "host/core/error.h"
#include "host/io/system_resources.h"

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

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

void check_output(const std::string& option, const std::string& path,
                  std::initializer_list<const char*> extensions,
                  std::initializer_list<std::string> inputs) {
  namespace fs = std::filesystem;
  const std::string ext = lower_extension(path);
  if (std::none_of(extensions.begin(), extensions.end(), [&](const char* e) { return ext == e; })) {
    std::string list;
    for (const char* e : extensions) list += (list.empty() ? "" : " or ") + std::string(e);
    throw InputError(option, "'" + path + "' must end in " + list);
  }
  for (const std::string& in : inputs) {
    if (in.empty()) continue;
    std::error_code ec, ec_out, ec_in;
    const fs::path out_path = fs::weakly_canonical(path, ec_out);
    const fs::path in_path = fs::weakly_canonical(in, ec_in);
    const bool same = fs::equivalent(path, in, ec) ||
                      (!ec_out && !ec_in && !out_path.empty() && out_path == in_path);
    if (same)
      throw InputError(option,
                       "'" + path + "' is the input file " + in + ": refusing to overwrite it");
  }
  const fs::path dir = fs::path(path).has_parent_path() ? fs::path(path).parent_path() : ".";
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw InputError(path, "the directory " + dir.string() + " does not exist");
  if (::access(dir.c_str(), W_OK) != 0)
    throw InputError(path, "the directory " + dir.string() + " is not writable");
}

std::uint64_t parse_byte_size(const std::string& option, const std::string& text) {
  std::size_t end = 0;
  while (end < text.size() && std::isdigit(static_cast<unsigned char>(text[end]))) ++end;
  std::string unit = text.substr(end);
  for (char& c : unit) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (!unit.empty() && unit.back() == 'B') unit.pop_back();
  if (unit.size() == 2 && unit[1] == 'I') unit.pop_back();  // KiB, MiB, ...
  const std::string units = "KMGT";
  const std::size_t power = unit.empty() ? 0 : units.find(unit) + 1;
  errno = 0;
  const unsigned long long n = end > 0 ? std::strtoull(text.substr(0, end).c_str(), nullptr, 10) : 0;
  if (end == 0 || unit.size() > 1 || (power == 0 && !unit.empty()) || errno == ERANGE ||
      n > (std::numeric_limits<std::uint64_t>::max() >> (10 * power)))
    throw InputError::value(option, "needs a size in bytes, optionally with a K, M, G or T "
                                    "suffix (powers of 1024), got '" + text + "'");
  return static_cast<std::uint64_t>(n) << (10 * power);
}

void add_memory_limit_option(CLI::App* cmd, std::string& limit) {
  cmd->add_option("--memory-limit", limit,
                  "Memory the command may use (bytes, or with K, M, G, T: powers of 1024); it "
                  "refuses to start when its estimated peak is larger (0: the system's "
                  "available memory)")
      ->capture_default_str();
}

void check_fits(const Footprint& footprint, const std::string& what, const std::string& output,
                std::uint64_t limit) {
  const std::optional<std::uint64_t> memory =
      limit > 0 ? std::optional<std::uint64_t>(limit) : available_memory_bytes();
  check_footprint(footprint, what, output, available_disk_bytes(output), memory, "memory-limit",
                  limit > 0 ? "--memory-limit" : "MemAvailable");
}

}  // namespace prt::cli

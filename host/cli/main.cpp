// prt: the precomputed radiance transfer baker and viewer. One executable, with subcommands.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <exception>
#include <stdexcept>
#include <filesystem>
#include <iostream>
#include <string>
#include <utility>
#include <vector>

#include "host/cl/cl_runtime.h"
#include "host/cli/commands.h"
#include "host/cli/option_checks.h"
#include "host/core/error.h"

#ifndef PRT_SOURCE_DIR
#error "PRT_SOURCE_DIR must be defined by the build"
#endif

namespace prt::cli {

namespace {
JsonStdout* active_json_stdout = nullptr;  // the one redirecting stdout now, if any
}  // namespace

void print_json(const nlohmann::json& j) {
  if (active_json_stdout) {
    active_json_stdout->print(j);
    return;
  }
  std::cout << j.dump(2) << "\n";
}

JsonStdout::JsonStdout(bool json) : json_(json && active_json_stdout == nullptr) {
  if (!json_) return;
  std::fflush(stdout);
  std::cout.flush();
  saved_ = dup(1);
  if (saved_ < 0 || dup2(2, 1) < 0) throw std::runtime_error("--json: cannot redirect stdout");
  active_json_stdout = this;
}

JsonStdout::~JsonStdout() { restore(); }

void JsonStdout::restore() {
  if (saved_ < 0) return;
  active_json_stdout = nullptr;
  std::fflush(stdout);
  std::cout.flush();
  dup2(saved_, 1);
  close(saved_);
  saved_ = -1;
}

void JsonStdout::print(const nlohmann::json& j) {
  if (!json_) return;
  restore();
  print_json(j);
  std::cout.flush();
}

std::string eta_text(double elapsed, double done, double total) {
  if (!(done > 0) || !(total > done)) return "";
  char buf[48];
  std::snprintf(buf, sizeof buf, "ETA %.0f s", elapsed * (total - done) / done);
  return buf;
}

std::string cli_message(const InputError& e) {
  if (!e.is_value()) return e.what();
  std::string flag = "--" + e.subject();
  std::replace(flag.begin(), flag.end(), '_', '-');
  return flag + ": " + e.problem();
}

int print_error(const std::exception_ptr& error, const std::string& where) {
  try {
    std::rethrow_exception(error);
  } catch (const prt::InputError& e) {
    std::fprintf(stderr, "prt: error: %s%s\n", where.c_str(), cli_message(e).c_str());
    return 1;
  } catch (const prt::cl::ClError& e) {
    std::fprintf(stderr, "prt: OpenCL error: %s%s\n", where.c_str(), e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "prt: internal error: %s%s\n", where.c_str(), e.what());
    return 2;
  } catch (...) {
    std::fprintf(stderr, "prt: internal error: %san exception of unknown type\n", where.c_str());
    return 2;
  }
}

std::string default_mesh_path() {
  // Looked up beside the sources the binary was built from, then in the working directory.
  for (const std::filesystem::path& p : {std::filesystem::path(PRT_SOURCE_DIR) / "meshes/bunny.obj",
                                         std::filesystem::path("meshes/bunny.obj")}) {
    std::error_code ec;
    if (std::filesystem::is_regular_file(p, ec) && std::filesystem::file_size(p, ec) > 0)
      return p.string();
  }
  return "";
}

}  // namespace prt::cli

int main(int argc, char** argv) {
  CLI::App app{
      "prt: precomputed radiance transfer with clustered PCA "
      "(Sloan, Hall, Hart, Snyder 2003)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "prt 0.1.0");
  prt::cli::register_demo(app);
  prt::cli::register_bake(app);
  prt::cli::register_compress(app);
  prt::cli::register_render(app);
  prt::cli::register_view(app);
  prt::cli::register_reference(app);
  prt::cli::register_info(app);
  prt::cli::register_export(app);
  prt::cli::register_mesh(app);
  prt::cli::register_devices(app);
  prt::cli::register_env(app);
  prt::cli::register_sh(app);
  prt::cli::register_bench(app);
  prt::cli::check_numeric_options(app);
  // Every error leaves as "prt: error: ..." with exit status 1, the parser's included; help and
  // --version print and exit 0.
  const std::vector<const CLI::App*> commands =
      std::as_const(app).get_subcommands([](const CLI::App*) { return true; });
  if (argc >= 2 && argv[1][0] != '-' &&
      std::none_of(commands.begin(), commands.end(),
                   [&](const CLI::App* c) { return c->check_name(argv[1]); })) {
    std::string names;
    for (const CLI::App* sub : commands) names += (names.empty() ? "" : ", ") + sub->get_name();
    std::fprintf(stderr, "prt: error: unknown command '%s' (one of: %s; prt --help says more)\n",
                 argv[1], names.c_str());
    return 1;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    std::fprintf(stderr, "prt: error: %s\n", e.what());
    return 1;
  } catch (...) {
    return prt::cli::print_error(std::current_exception());
  }
  return 0;
}

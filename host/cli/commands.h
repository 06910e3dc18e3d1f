// Subcommands of the `prt` executable. Each register_* adds its subcommand (with options and a
// callback) to the application; callbacks throw prt::InputError for bad input, which main()
// prints as "prt: error: <file or option>: <problem>" with exit status 1.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <exception>
#include <string>

#include "host/core/error.h"
#include "host/cpca/cpca.h"

namespace prt::cli {

void register_mesh(CLI::App& app);       // prt mesh info | generate | subdivide
void register_devices(CLI::App& app);    // prt devices
void register_env(CLI::App& app);        // prt env info
void register_sh(CLI::App& app);         // prt sh check
void register_demo(CLI::App& app);       // prt demo: the main job on the built-in default scene
void register_bake(CLI::App& app);       // prt bake
void register_info(CLI::App& app);       // prt info (bake files; later compressed files)
void register_export(CLI::App& app);     // prt export --npy | --npz | --pifu (cmd_export.cpp)
void register_bench(CLI::App& app);      // prt bench bake (and compress, below)
void register_compress(CLI::App& app);   // prt compress
void register_render(CLI::App& app);     // prt render (host/cli/cmd_render.cpp)
void register_view(CLI::App& app);       // prt view: the desktop viewer (host/cli/cmd_view.cpp)
void register_reference(CLI::App& app);  // prt reference: end-to-end error (cmd_reference.cpp)
// prt bench compress (host/cli/cmd_compress.cpp), registered under `bench` by register_bench.
void register_bench_compress(CLI::App& bench);
// prt bench coherence (host/cli/cmd_compress.cpp), registered under `bench` by register_bench.
void register_bench_coherence(CLI::App& bench);
// prt bench render (host/cli/cmd_render.cpp), registered under `bench` by register_bench.
void register_bench_render(CLI::App& bench);
// prt bench tradeoff (host/cli/cmd_tradeoff.cpp), registered under `bench` by register_bench.
void register_bench_tradeoff(CLI::App& bench);
// prt bench subsurface (host/cli/cmd_bench_subsurface.cpp), registered under `bench`.
void register_bench_subsurface(CLI::App& bench);
// prt bench cpca-search (host/cli/cmd_bench_cpca_search.cpp), registered under `bench`.
void register_bench_cpca_search(CLI::App& bench);
// The CPCA options prt compress and prt bench cpca-search share (defined in cmd_compress.cpp):
// --max-iterations, --lloyd-iterations, --seed, --threads.
void add_cpca_pass_options(CLI::App* cmd, cpca::Options& o);

// Prints a JSON document to stdout (two-space indent, trailing newline).
void print_json(const nlohmann::json& j);

// --json on a command that also prints tables for people: with `json` true, stdout points at
// stderr from construction until print() (or destruction), so the tables and notes go to
// stderr and the one JSON document that print() writes is all of stdout. print_json while one
// is active prints through it. With `json` false (or another one active) it does nothing and
// print() prints nothing.
class JsonStdout {
 public:
  explicit JsonStdout(bool json);
  ~JsonStdout();
  JsonStdout(const JsonStdout&) = delete;
  JsonStdout& operator=(const JsonStdout&) = delete;
  void print(const nlohmann::json& j);

 private:
  void restore();
  bool json_;
  int saved_ = -1;  // the real stdout while redirected
};

// "ETA 12 s" for `done` of `total` units after `elapsed` seconds ("" before the first unit).
std::string eta_text(double elapsed, double done, double total);

// The message of an InputError as the command line prints it: a bad value of a named parameter
// (InputError::value, "exit_order") under its flag ("--exit-order: ..."), anything else as is.
std::string cli_message(const InputError& e);

// Prints a failed command's error on stderr as `prt` does for every command ("prt: error: ...",
// "prt: OpenCL error: ...", "prt: internal error: ..."), with `where` (e.g. "rank 1 of 4: ")
// before the message, and returns the exit status: 1, or 2 for an internal error.
int print_error(const std::exception_ptr& error, const std::string& where = "");

// The built-in default mesh: meshes/bunny.obj from the source tree (written by
// meshes/fetch_bunny.sh) when present, else "" (the caller then generates a scene).
std::string default_mesh_path();

}  // namespace prt::cli

namespace prt::cl {
struct DeviceInfo;
}
namespace prt {
struct ValidationReport;
}

namespace prt::cli {

// JSON forms shared by several subcommands.
nlohmann::json device_json(const cl::DeviceInfo& device);
nlohmann::json report_json(const ValidationReport& report);
// Human-readable validation summary on stderr ("warning: ..." lines).
void print_report(const std::string& path, const ValidationReport& report);

}  // namespace prt::cli

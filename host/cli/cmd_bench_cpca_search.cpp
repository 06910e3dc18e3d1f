// prt bench cpca-search BAKE.prtb: iterative CPCA of one bake with the full search and with the
// candidate or exact-bound search (host/cpca/cpca.h, Search), error and time side by side in one
// run, and whether the two models are the same (docs/scale.md, "CPCA candidate search").
#include <sys/resource.h>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "host/cli/commands.h"
#include "host/core/error.h"
#include "host/cpca/cpca.h"
#include "host/io/bake_file.h"
#include "host/io/cpca_file.h"

namespace prt::cli {
namespace {

// CPU seconds of this process so far, user and system, every thread.
double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  const auto s = [](const timeval& t) {
    return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec);
  };
  return s(u.ru_utime) + s(u.ru_stime);
}

struct SearchRun {
  cpca::Search search;
  cpca::Model model;
  cpca::Stats stats;
  double cpu = 0;
};

SearchRun run_search(const BakeFile& bake, cpca::Options o, cpca::Search search) {
  o.search = search;
  SearchRun r{search, {}, {}, 0};
  const double cpu0 = cpu_seconds();
  r.model = compress_bake(bake, o, &r.stats);
  r.cpu = cpu_seconds() - cpu0;
  std::fprintf(stderr, "bench cpca-search: %-10s %.2f s (CPU %.2f s), relative error %.6e\n",
               cpca::to_string(search), r.stats.seconds, r.cpu, r.stats.relative_error);
  return r;
}

bool same_model(const cpca::Model& a, const cpca::Model& b) {
  return a.clusters == b.clusters && a.max_pca == b.max_pca && a.pca_count == b.pca_count &&
         a.assignment == b.assignment && a.means == b.means && a.basis == b.basis &&
         a.weights == b.weights;
}

}  // namespace

void register_bench_cpca_search(CLI::App& bench) {
  auto* cmd = bench.add_subcommand(
      "cpca-search",
      "Iterative CPCA with the full search and with the candidate or exact-bound search (--search "
      "of prt compress): error, time and the scores computed side by side, and whether the models "
      "match");
  struct Opts {
    std::string in;
    cpca::Options cpca;
    std::string search = "candidates";
    int repeat = 1;
    std::size_t lbg_sample = 0;
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  o->cpca.clusters = 256;
  cmd->add_option("BAKE", o->in, "Bake file (.prtb); docs/scale.md uses the bunny glossy 25 x 25")
      ->required();
  cmd->add_option("--clusters", o->cpca.clusters, "Number of clusters m_c")->capture_default_str();
  cmd->add_option("--pca", o->cpca.pca, "PCA vectors per cluster n'")->capture_default_str();
  add_cpca_pass_options(cmd, o->cpca);
  cmd->add_option("--search", o->search,
                  "The search compared with full: candidates or exact-bound (--search of prt "
                  "compress)")
      ->check(CLI::IsMember({"candidates", "exact-bound"}))
      ->capture_default_str();
  cmd->add_option("--lbg-sample", o->lbg_sample,
                  "LBG on this many points per cluster (--lbg-sample of prt compress) for the "
                  "compared search only; full always runs LBG on every point")
      ->capture_default_str();
  cmd->add_option("--repeat", o->repeat,
                  "Runs of each search, alternating full and --search (the table lists each)")
      ->capture_default_str();
  cmd->add_flag("--json", o->json, "Print every run as JSON on stdout");
  cmd->callback([o] {
    JsonStdout out(o->json);
    cpca::validate_options(o->cpca);
    if (o->lbg_sample > cpca::kMaxLbgSample)
      throw InputError("--lbg-sample",
                       "must be at most " + std::to_string(cpca::kMaxLbgSample));
    if (o->repeat < 1) throw InputError("--repeat", "must be at least 1");
    const cpca::Search other = cpca::parse_search(o->search);
    const BakeFile bake = read_bake(o->in);
    if (bake.header.vertices == 0) throw InputError(o->in, "the bake has no vertices");
    std::vector<SearchRun> runs;
    for (int i = 0; i < o->repeat; ++i)
      for (cpca::Search s : {cpca::Search::Full, other}) {
        cpca::Options run = o->cpca;
        run.lbg_sample = s == cpca::Search::Full ? 0 : o->lbg_sample;
        runs.push_back(run_search(bake, run, s));
      }
    const SearchRun& full = runs[runs.size() - 2];
    const SearchRun& cand = runs.back();
    std::printf(
        "# CPCA search: %s, %zu vertices x %zu floats, m_c %zu, n' %d, iterative, %s threads, "
        "LBG sample of the compared search %zu per cluster (0: every point)\n\n",
        o->in.c_str(), full.model.points, full.model.dims, o->cpca.clusters, o->cpca.pca,
        o->cpca.threads == 0 ? "all" : std::to_string(o->cpca.threads).c_str(), o->lbg_sample);
    std::printf(
        "| search | seconds | CPU seconds | LBG s | iterative s | passes | scores computed | "
        "squared error | relative error |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    nlohmann::json rows = nlohmann::json::array();
    for (const SearchRun& r : runs) {
      std::printf("| %s | %.2f | %.2f | %.2f | %.2f | %d | %.4f | %.6g | %.6e |\n",
                  cpca::to_string(r.search), r.stats.seconds, r.cpu, r.stats.lbg_seconds,
                  r.stats.iterate_seconds, r.stats.iterations, r.stats.scored_fraction,
                  r.stats.squared_error, r.stats.relative_error);
      rows.push_back({{"search", cpca::to_string(r.search)},
                      {"seconds", r.stats.seconds},
                      {"cpu_seconds", r.cpu},
                      {"lbg_seconds", r.stats.lbg_seconds},
                      {"iterate_seconds", r.stats.iterate_seconds},
                      {"iterations", r.stats.iterations},
                      {"scored_fraction", r.stats.scored_fraction},
                      {"squared_error", r.stats.squared_error},
                      {"relative_error", r.stats.relative_error}});
    }
    const double error_ratio = full.stats.relative_error > 0
                                   ? cand.stats.relative_error / full.stats.relative_error
                                   : 1.0;
    const bool same = same_model(full.model, cand.model);
    std::printf(
        "\n%s / full (last runs): relative error %.4fx, time %.3fx (%.2fx less), "
        "CPU time %.3fx, iterative passes' time %.3fx; models %s\n",
        cpca::to_string(cand.search), error_ratio, cand.stats.seconds / full.stats.seconds,
        full.stats.seconds / cand.stats.seconds, cand.cpu / full.cpu,
        full.stats.iterate_seconds > 0 ? cand.stats.iterate_seconds / full.stats.iterate_seconds
                                       : 1.0,
        same ? "identical" : "differ");
    out.print({{"input", o->in},
               {"clusters", o->cpca.clusters},
               {"pca", o->cpca.pca},
               {"lbg_sample", o->lbg_sample},
               {"runs", rows},
               {"error_ratio", error_ratio},
               {"time_ratio", cand.stats.seconds / full.stats.seconds},
               {"identical", same}});
  });
}

}  // namespace prt::cli

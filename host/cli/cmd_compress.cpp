// prt compress IN.prtb -o OUT.cpca: clustered PCA of a bake's transfer (host/cpca/cpca.h), and
// prt bench compress IN.prtb: the CPCA benchmark of docs/cpca.md (error against storage, VQ +
// static PCA against iterative CPCA, PCA / VQ / CPCA at equal render cost), with a PNG chart.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "host/io/atomic_file.h"
#include "host/io/bake_file.h"
#include "host/cli/command_job.h"
#include "host/cli/commands.h"
#include "host/dist/compress_fingerprint.h"
#if PRT_HAVE_MPI
#include "host/dist/mpi_cpca_share.h"
#include "host/dist/mpi_job_check.h"
#endif
#include "host/cli/option_checks.h"
#include "host/cpca/coherence.h"
#include "host/cpca/cpca_share.h"
#include "host/cpca/cpca.h"
#include "host/cpca/supercluster.h"
#include "render/cpu/renderer_limits.h"
#include "host/io/cpca_file.h"
#include "host/io/system_resources.h"
#include "host/core/error.h"
#include "host/io/plot.h"

namespace prt::cli {
namespace {

// Stderr progress of a compression: one line per phase change, then one per iteration, with
// the time left in the phase at its rate so far (an upper bound for iterations, which stop
// early when the error stops falling).
cpca::Progress stderr_progress(bool enabled) {
  if (!enabled) return {};
  struct Phase {
    std::string name;
    std::chrono::steady_clock::time_point start;
  };
  auto phase_state = std::make_shared<Phase>();
  return [phase_state](const char* phase, int step, int total, double error) {
    const auto now = std::chrono::steady_clock::now();
    if (phase_state->name != phase) *phase_state = {phase, now};
    const double elapsed = std::chrono::duration<double>(now - phase_state->start).count();
    if (total > 0) {
      const std::string eta = eta_text(elapsed, step, total);
      std::fprintf(stderr, "compress: %-8s %d/%d  squared error %.6g%s%s\n", phase, step, total,
                   error, eta.empty() ? "" : ", ", eta.c_str());
    } else {
      std::fprintf(stderr, "compress: %-8s %d  squared error %.6g\n", phase, step, error);
    }
  };
}

nlohmann::json options_json(const cpca::Options& o) {
  return {{"clusters", o.clusters},
          {"pca", o.pca},
          {"pca_max", o.pca_max},
          {"method", cpca::to_string(o.method)},
          {"search", cpca::to_string(o.search)},
          {"adaptive", o.adaptive},
          {"target_error", o.target_error},
          {"max_iterations", o.max_iterations},
          {"lloyd_iterations", o.lloyd_iterations},
          {"lbg_sample", o.lbg_sample},
          {"seed", o.seed}};
}

// Floats of the uncompressed transfer: P x D.
double uncompressed_floats(std::size_t points, std::size_t dims) {
  return static_cast<double>(points) * static_cast<double>(dims);
}

struct RunResult {
  cpca::Model model;
  cpca::Stats stats;
};

RunResult run(const BakeFile& bake, const cpca::Options& o, const cpca::Progress& progress = {},
              cpca::CpcaShare* share = nullptr) {
  RunResult r;
  r.model = compress_bake(bake, o, &r.stats, progress, share);
  return r;
}

// The processes that run one `prt compress` (host/cli/command_job.h): every rank reads the bake
// and compresses it with the others (host/dist/mpi_cpca_share.h); rank 0 writes the file.
class CompressJob : public CommandJob {
 public:
  CompressJob() : CommandJob("a compression") {}

  // Stops the job if any rank has other options or read another bake than rank 0.
  void check_same(const cpca::Options& options, const dist::CompressJobOptions& job,
                  const BakeFile& bake) const {
#if PRT_HAVE_MPI
    if (shared())
      dist::check_same_job(
          *session(), "compress",
          {{dist::compress_options_fingerprint(options, job),
            "got other compress options than rank 0"},
           {dist::bake_file_fingerprint(bake), "read another bake file than rank 0"}});
#else
    (void)options;
    (void)job;
    (void)bake;
#endif
  }
  // The share the compression runs on; null alone.
  cpca::CpcaShare* share() {
#if PRT_HAVE_MPI
    if (shared() && !share_) share_ = std::make_unique<dist::MpiCpcaShare>(*session());
#endif
    return share_.get();
  }
  // The exchanges of the compression: their count and the bytes of every rank's parts (each
  // delivered to every other rank); on rank 0. Zero alone.
  std::pair<std::size_t, double> exchanged() const {
#if PRT_HAVE_MPI
    if (const auto* s = dynamic_cast<const dist::MpiCpcaShare*>(share_.get()))
      return {s->exchanges(), s->bytes_sent() + s->bytes_received()};
#endif
    return {0, 0.0};
  }

 private:
  std::unique_ptr<cpca::CpcaShare> share_;
};

// --max-clusters-per-draw: "" (none), "auto", or a whole number >= 1. Returns 0 for none, and
// kAuto for auto.
constexpr std::size_t kAutoPerDraw = static_cast<std::size_t>(-1);
std::size_t parse_per_draw(const std::string& text, std::size_t clusters) {
  if (text.empty()) return 0;
  if (text == "auto") return kAutoPerDraw;
  std::size_t used = 0;
  unsigned long long v = 0;
  try {
    if (text.find_first_not_of("0123456789") != std::string::npos) throw std::invalid_argument("");
    v = std::stoull(text, &used);
  } catch (const std::exception&) {
    throw InputError("--max-clusters-per-draw",
                     "'" + text + "' is not a whole number of clusters or 'auto'");
  }
  if (v == 0) throw InputError("--max-clusters-per-draw", "must be at least 1, got 0");
  if (v > clusters)
    throw InputError("--max-clusters-per-draw",
                     std::to_string(v) + " is above the " + std::to_string(clusters) +
                         " clusters of --clusters (one supercluster holds at most all of them)");
  return static_cast<std::size_t>(v);
}

// A parsed --max-clusters-per-draw (0, kAutoPerDraw or K) checked against the uniform block
// renderer_limits.h plans for, from the largest n' the options allow (the model's is at most
// that), before any work: auto becomes the most clusters that fit (at most --clusters); a K
// that does not fit is refused naming the largest that does.
std::size_t resolve_per_draw(std::size_t per_draw, const cpca::Options& co,
                             const BakeHeader& bake) {
  if (per_draw == 0) return 0;
  const int most_pca = co.method == cpca::Method::Vq ? 0
                       : co.adaptive ? (co.pca_max > 0 ? co.pca_max : std::max(2 * co.pca, 1))
                                     : co.pca;
  const std::size_t block = gl::cluster_block_bytes(most_pca + 1, static_cast<int>(bake.rows()));
  const std::size_t fit = gl::kPlannedUniformBlockBytes / block;
  if (per_draw == kAutoPerDraw) {
    if (fit == 0)
      throw InputError("--max-clusters-per-draw",
                       "auto: one cluster's constants (" + std::to_string(block) +
                           " bytes) exceed a " + std::to_string(gl::kPlannedUniformBlockBytes) +
                           "-byte uniform block");
    return std::min(fit, co.clusters);
  }
  if (per_draw > fit)
    throw InputError("--max-clusters-per-draw",
                     std::to_string(per_draw) + " clusters of " + std::to_string(block) +
                         " bytes each exceed a " + std::to_string(gl::kPlannedUniformBlockBytes) +
                         "-byte uniform block (the largest that fits is " + std::to_string(fit) +
                         ")");
  return per_draw;
}

}  // namespace

void add_cpca_pass_options(CLI::App* cmd, cpca::Options& o) {
  cmd->add_option("--max-iterations", o.max_iterations, "Cap on iterative reassignment passes")
      ->capture_default_str();
  cmd->add_option("--lloyd-iterations", o.lloyd_iterations, "Lloyd passes after each LBG split")
      ->capture_default_str();
  cmd->add_option("--seed", o.seed, "Seed of the cluster splits")->capture_default_str();
  cmd->add_option("--threads", o.threads, "Worker threads (0: one per core)")
      ->capture_default_str();
}

void register_compress(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "compress", "Compress a bake's transfer with clustered PCA (VQ, static or iterative)");
  struct Opts {
    std::string in, out, method = "iterative", search = "full";
    cpca::Options cpca;
    bool json = false, quiet = false, keep_reference = false;
    double coherence = 0;
    std::string per_draw;
    std::string memory_limit = "0";  // --memory-limit (0: the system's available memory)
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("BAKE", o->in, "Bake file (.prtb) from prt bake")->required();
  cmd->add_option("-o,--output", o->out, "Output compressed file (.cpca), written atomically")
      ->required();
  cmd->add_option("--clusters", o->cpca.clusters, "Number of clusters m_c")->capture_default_str();
  cmd->add_option("--pca", o->cpca.pca,
                  "PCA vectors per cluster n' (with --adaptive: the average budget)")
      ->capture_default_str();
  cmd->add_option("--pca-max", o->cpca.pca_max,
                  "With --adaptive: the most PCA vectors one cluster may get (0: 2 x --pca)")
      ->capture_default_str();
  cmd->add_option("--method", o->method,
                  "vq (clusters only, n' = 0), static (VQ, then PCA per cluster), iterative "
                  "(reassign by reconstruction error until the error stops falling)")
      ->check(CLI::IsMember({"vq", "static", "iterative"}))
      ->capture_default_str();
  cmd->add_option("--search", o->search,
                  "How the reassignment finds each vertex's cluster: full (score every "
                  "cluster; the reference), exact-bound (score only the clusters a lower bound "
                  "cannot rule out: full's model byte for byte) or candidates (score only the "
                  "16 clusters of the nearest means, and refit from the previous PCA vectors: "
                  "faster, error within 1% of full's; docs/cpca.md)")
      ->check(CLI::IsMember({"full", "exact-bound", "candidates"}))
      ->capture_default_str();
  cmd->add_flag("--adaptive", o->cpca.adaptive,
                "Per-cluster n': give vectors where they reduce the error most, under the "
                "--pca average budget (or until --target-error)");
  cmd->add_option("--target-error", o->cpca.target_error,
                  "With --adaptive: stop adding vectors once the relative squared error "
                  "(error / |data|^2) is at most this (0: use the whole budget)")
      ->capture_default_str();
  add_cpca_pass_options(cmd, o->cpca);
  cmd->add_option("--lbg-sample", o->cpca.lbg_sample,
                  "LBG on this many points per cluster, then 2 Lloyd passes over every point (0: "
                  "LBG on every point); faster LBG, another start")
      ->capture_default_str();
  cmd->add_flag("--keep-uncompressed", o->keep_reference,
                "Store the uncompressed transfer too (the viewer's ground-truth mode)");
  cmd->add_option("--coherence", o->coherence,
                  "After CPCA, move vertices to a neighbouring triangle's cluster so that fewer "
                  "triangles straddle clusters, while the squared error rises by at most this "
                  "fraction (e.g. 0.05; 0: off)")
      ->capture_default_str();
  cmd->add_option("--max-clusters-per-draw", o->per_draw,
                  "Group clusters into superclusters drawn in one call each, at most this many "
                  "clusters (or 'auto': as many as a 64 KiB uniform block holds) per draw; "
                  "stored for the renderer's supercluster mode");
  add_memory_limit_option(cmd, o->memory_limit);
  cmd->add_flag("--json", o->json, "Print a JSON summary on stdout");
  cmd->add_flag("-q,--quiet", o->quiet, "No progress on stderr (warnings still print)");
  const auto body = [o](CompressJob& job) {
    cpca::Options co = o->cpca;
    co.method = cpca::parse_method(o->method);
    co.search = cpca::parse_search(o->search);
    if (co.method == cpca::Method::Vq) co.pca = 0;
    cpca::validate_options(co);  // before reading anything
    const std::uint64_t memory_limit = parse_byte_size("memory-limit", o->memory_limit);
    if (!std::isfinite(o->coherence) || o->coherence < 0)
      throw InputError("--coherence",
                       "must be a finite number >= 0 (the allowed relative rise "
                       "of the squared error), got " +
                           std::to_string(o->coherence));
    std::size_t per_draw = parse_per_draw(o->per_draw, co.clusters);
    check_output("--output", o->out, {".cpca"}, {o->in});
    // The header first, to refuse what cannot fit before anything large is read; then the
    // transfer, and the mesh only after the compression, so that CPCA's working set and the
    // mesh are not held together (docs/scale.md).
    const BakeHeader header = read_bake(o->in, BakeParts::Header).header;
    if (header.vertices == 0) throw InputError(o->in, "the bake has no vertices to compress");
    const Footprint footprint = compress_footprint(header, co, o->keep_reference);
    check_fits(footprint, "the compression", o->out, memory_limit);
    per_draw = resolve_per_draw(per_draw, co, header);
    BakeFile bake = read_bake(o->in, BakeParts::Transfer);
    if (bake.header != header)
      throw InputError(o->in,
                       "changed while it was read: its header is no longer the one read "
                       "first");
    job.check_same(co, {o->keep_reference, o->coherence, o->per_draw}, bake);
    RunResult r = run(bake, co, stderr_progress(!o->quiet && job.root()), job.share());
    if (!job.root()) {  // rank 0 writes the file
      job.wait_for_root();
      return;
    }
    const std::uint64_t input_transfer_bytes = bake.transfer.size() * sizeof(float);
    read_bake_mesh(o->in, bake);
    const std::uint32_t* triangles = bake.mesh.triangle_indices();
    cpca::CoherenceStats coherence;
    coherence.error_before = coherence.error_after = r.stats.squared_error;
    coherence.overdraw_before = coherence.overdraw_after =
        cpca::overdraw(r.model.assignment, triangles, bake.mesh.triangles.size());
    if (o->coherence > 0) {
      coherence = cpca::make_coherent(bake.transfer.data(), r.model, triangles,
                                      bake.mesh.triangles.size(), o->coherence, co.threads);
      cpca::Stats after = cpca::evaluate(r.model, bake.transfer.data());
      after.iterations = r.stats.iterations;
      after.error_history = r.stats.error_history;
      after.error_history.push_back(after.squared_error);
      after.seconds = r.stats.seconds;
      r.stats = std::move(after);
      if (!o->quiet)
        std::fprintf(stderr,
                     "compress: coherence W %g: %zu vertices moved, overdraw %.4f -> %.4f, "
                     "squared error %.6g -> %.6g (%+.3f%%)\n",
                     o->coherence, coherence.moved, coherence.overdraw_before,
                     coherence.overdraw_after, coherence.error_before, coherence.error_after,
                     100 * coherence.relative_rise);
    }
    CpcaFile file =
        make_cpca_file(std::move(bake), std::move(r.model), r.stats, co, o->keep_reference);
    const cpca::Model& model = file.model;
    triangles = file.mesh.triangle_indices();
    const std::size_t triangle_count = file.mesh.triangles.size();
    file.header.coherence = o->coherence;
    file.header.error_before_coherence = coherence.error_before;
    file.header.overdraw_before_coherence = coherence.overdraw_before;
    cpca::SuperclusterStats super;
    if (per_draw > 0) {
      if (per_draw > model.clusters) {
        std::fprintf(stderr,
                     "warning: --max-clusters-per-draw %zu is above the %zu clusters CPCA made "
                     "(duplicate points); using %zu\n",
                     per_draw, model.clusters, model.clusters);
        per_draw = model.clusters;
      }
      file.supercluster_of = cpca::group_superclusters(model.assignment, model.clusters, triangles,
                                                       triangle_count, per_draw);
      super = cpca::supercluster_stats(model.assignment, file.supercluster_of, triangles,
                                       triangle_count);
      file.header.superclusters = static_cast<std::uint32_t>(super.superclusters);
      file.header.max_clusters_per_draw = static_cast<std::uint32_t>(per_draw);
    }
    write_cpca(o->out, file);
    const auto [exchanges, exchanged_bytes] = job.exchanged();
    const double stored = cpca::storage_floats(model);
    const double ratio = uncompressed_floats(model.points, model.dims) / std::max(stored, 1.0);
    const auto bytes = std::filesystem::file_size(o->out);
    if (o->json) {
      nlohmann::json j = {{"input", o->in},
                          {"output", o->out},
                          {"bytes", bytes},
                          {"vertices", model.points},
                          {"dims", model.dims},
                          {"clusters", model.clusters},
                          {"clusters_requested", co.clusters},
                          {"pca", co.adaptive ? nlohmann::json(model.pca_count)
                                              : nlohmann::json(model.max_pca)},
                          {"average_pca", r.stats.average_pca},
                          {"method", cpca::to_string(co.method)},
                          {"adaptive", co.adaptive},
                          {"squared_error", r.stats.squared_error},
                          {"relative_error", r.stats.relative_error},
                          {"data_squared_norm", r.stats.data_squared_norm},
                          {"error_history", r.stats.error_history},
                          {"storage_floats", stored},
                          {"compression_ratio", ratio},
                          {"seconds", r.stats.seconds},
                          {"iterations", r.stats.iterations},
                          {"lbg_seconds", r.stats.lbg_seconds},
                          {"iterate_seconds", r.stats.iterate_seconds},
                          {"scored_fraction", r.stats.scored_fraction},
                          {"processes", job.size()},
                          {"exchanges", exchanges},
                          {"exchanged_bytes", exchanged_bytes},
                          {"peak_memory_bytes", peak_rss_bytes()},
                          {"estimated_peak_bytes", footprint.peak_bytes},
                          {"input_transfer_bytes", input_transfer_bytes},
                          {"coherence",
                           {{"bound", o->coherence},
                            {"moved", coherence.moved},
                            {"rounds", coherence.rounds},
                            {"overdraw_before", coherence.overdraw_before},
                            {"overdraw_after", coherence.overdraw_after},
                            {"squared_error_before", coherence.error_before},
                            {"squared_error_after", coherence.error_after},
                            {"relative_rise", coherence.relative_rise}}},
                          {"superclusters", super.superclusters},
                          {"max_clusters_per_draw", per_draw},
                          {"supercluster_triangles_drawn", super.triangles_drawn},
                          {"supercluster_overdraw", super.overdraw},
                          {"options", options_json(co)}};
      print_json(j);
      job.wait_for_root();
      return;
    }
    std::printf(
        "%s: %s CPCA of %zu vertices x %zu floats: %zu clusters, n' %s%.2f, "
        "relative squared error %.4g (squared error %.6g), %d iteration%s, %.2f s, "
        "compression %.1fx, %ju bytes\n",
        o->out.c_str(), cpca::to_string(co.method), model.points, model.dims, model.clusters,
        co.adaptive ? "average " : "", r.stats.average_pca, r.stats.relative_error,
        r.stats.squared_error, r.stats.iterations, r.stats.iterations == 1 ? "" : "s",
        r.stats.seconds, ratio, static_cast<std::uintmax_t>(bytes));
    if (o->coherence > 0)
      std::printf(
          "coherence W %g: overdraw %.4f -> %.4f, squared error %+.3f%%, %zu vertices moved\n",
          o->coherence, coherence.overdraw_before, coherence.overdraw_after,
          100 * coherence.relative_rise, coherence.moved);
    if (per_draw > 0)
      std::printf(
          "superclusters: %zu of at most %zu clusters: %zu draws (1 + %zu), triangles "
          "drawn %.4f x the mesh (per cluster %.4f)\n",
          super.superclusters, per_draw, super.superclusters + 1, super.superclusters,
          super.overdraw, coherence.overdraw_after);
    if (job.size() > 1)
      std::printf("shared by %d ranks: %zu exchanges, %.4g MB\n", job.size(), exchanges,
                  exchanged_bytes / 1e6);
    job.wait_for_root();
  };
  cmd->callback([body] {
    CompressJob job;
    try {
      body(job);
    } catch (...) {
      job.fail(std::current_exception());
    }
  });
}

// ---- prt bench compress ------------------------------------------------------------------------

namespace {

struct Point {
  std::string series;
  std::size_t clusters;
  int pca;
  std::string method;
  double storage, squared_error, relative_error, seconds;
  int iterations;
};

std::string csv_line(const Point& p) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s,%zu,%d,%s,%.0f,%.9g,%.9g,%.4f,%d\n", p.series.c_str(),
                p.clusters, p.pca, p.method.c_str(), p.storage, p.squared_error, p.relative_error,
                p.seconds, p.iterations);
  return buf;
}

Point measure(const BakeFile& bake, const std::string& series, std::size_t clusters, int pca,
              cpca::Method method, int max_iterations, std::uint64_t seed) {
  cpca::Options o;
  o.clusters = clusters;
  o.pca = method == cpca::Method::Vq ? 0 : pca;
  o.method = method;
  o.max_iterations = max_iterations;
  o.seed = seed;
  const RunResult r = run(bake, o);
  Point p{series,
          r.model.clusters,
          r.model.max_pca,
          cpca::to_string(method),
          cpca::storage_floats(r.model),
          r.stats.squared_error,
          r.stats.relative_error,
          r.stats.seconds,
          r.stats.iterations};
  std::fprintf(stderr,
               "bench compress: %-6s m_c %5zu n' %2d %-9s  rel err %.4e  %.2f s, %d passes\n",
               series.c_str(), p.clusters, p.pca, p.method.c_str(), p.relative_error, p.seconds,
               p.iterations);
  return p;
}

std::vector<std::size_t> parse_list(const std::string& text, const char* option) {
  std::vector<std::size_t> v;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    const std::string part = text.substr(start, comma - start);
    try {
      std::size_t used = 0;
      const unsigned long value = std::stoul(part, &used);
      if (used != part.size()) throw std::invalid_argument(part);
      v.push_back(value);
    } catch (const std::exception&) {
      throw InputError(option, "'" + text + "' is not a comma-separated list of integers");
    }
    start = comma + 1;
  }
  return v;
}

}  // namespace

namespace {

// The options of `prt bench compress`.
struct CompressBenchOptions {
  std::string in, out_dir = "bench-out", pcas = "0,1,2,4,8,16", clusters = "1,4,16,64,256";
  std::string curve_method = "iterative";
  int curve_iterations = 4;
  std::size_t main_clusters = 256;
  int main_pca = 8;
  int max_iterations = 20;
  std::uint64_t seed = 1;
  bool json = false;
};
// One run of `prt bench compress` on one bake: the sections of its report, in order, each
// adding its points.
class CompressBench {
 public:
  explicit CompressBench(const CompressBenchOptions& options) : o(&options) {
    pcas = parse_list(o->pcas, "--pca-list");
    clusters = parse_list(o->clusters, "--cluster-list");
    bake = read_bake(o->in);
    if (bake.header.vertices == 0) throw InputError(o->in, "the bake has no vertices");
    std::filesystem::create_directories(o->out_dir);
    P = bake.header.vertices;
    D = cpca_point_dims(bake.header);
    std::printf("# CPCA benchmark: %s, %zu vertices x %zu floats (%s, %u channel(s), %u x %u)\n\n",
                o->in.c_str(), P, D, to_string(bake.header.kind), bake.header.channels,
                bake.header.rows(), bake.header.cols());
  }
  void run() {
    main_comparison();
    if (bake.header.albedo) albedo_fold();
    equal_cost();
    if (bake.header.channels == 3) channels();
    error_storage();
    write_outputs();
  }

 private:
  void main_comparison();
  void equal_cost();
  void channels();
  void albedo_fold();
  void error_storage();
  void write_outputs() const;

  const CompressBenchOptions* o;
  std::vector<std::size_t> pcas, clusters;
  BakeFile bake;
  std::size_t P = 0, D = 0;
  std::vector<Point> points;
  Point iterative;  // the main comparison's iterative CPCA
  double full = 0;  // uncompressed floats
  std::string png;  // the error-storage chart
};

// 1. Main comparison at m_c, n'.
void CompressBench::main_comparison() {
  const Point vq_static =
      measure(bake, "main", o->main_clusters, o->main_pca, cpca::Method::Static, 0, o->seed);
  iterative = measure(bake, "main", o->main_clusters, o->main_pca, cpca::Method::Iterative,
                      o->max_iterations, o->seed);
  points.push_back(vq_static);
  points.push_back(iterative);
  std::printf("## VQ + static PCA against iterative CPCA (m_c = %zu, n' = %d)\n\n",
              o->main_clusters, o->main_pca);
  std::printf("| method | seconds | iterations | squared error | relative error |\n");
  std::printf("|---|---:|---:|---:|---:|\n");
  for (const Point* p : {&vq_static, static_cast<const Point*>(&iterative)})
    std::printf("| %s | %.2f | %d | %.6g | %.4e |\n",
                p->method == "static" ? "VQ + static PCA" : "iterative CPCA", p->seconds,
                p->iterations, p->squared_error, p->relative_error);
  std::printf("\nIterative / static squared error: %.3f\n\n",
              iterative.squared_error / std::max(vq_static.squared_error, 1e-300));
}

// 2. Equal render cost. Per vertex the GPU forms e_p from n' + 1 N_r-vectors; per frame the
// CPU computes m_c (n' + 1) of them. Global PCA with n' vectors costs the same per vertex as
// CPCA (it has n' + 1 constants; CPU cost is lower); VQ costs less per vertex (1), so it gets
// the same CPU constants as CPCA: m_c (n' + 1) clusters.
void CompressBench::equal_cost() {
  const std::size_t vq_clusters = o->main_clusters * static_cast<std::size_t>(o->main_pca + 1);
  const Point pca = measure(bake, "equal", 1, o->main_pca, cpca::Method::Static, 0, o->seed);
  const Point vq = measure(bake, "equal", vq_clusters, 0, cpca::Method::Vq, 0, o->seed);
  points.push_back(pca);
  points.push_back(vq);
  std::printf("## Equal render cost\n\n");
  std::printf(
      "| representation | m_c | n' | GPU N_r-vectors per vertex | CPU constants per frame "
      "| storage floats | relative error | seconds |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|\n");
  const auto row = [](const char* name, const Point& p) {
    std::printf("| %s | %zu | %d | %d | %zu | %.0f | %.4e | %.2f |\n", name, p.clusters, p.pca,
                p.pca + 1, p.clusters * static_cast<std::size_t>(p.pca + 1), p.storage,
                p.relative_error, p.seconds);
  };
  row("global PCA", pca);
  row("VQ", vq);
  row("CPCA (iterative)", iterative);
  std::printf("\n");
}

// 2b. Colour channels: one point per vertex with the channels concatenated (what prt
// compress does: shared clusters and weights) against each channel compressed on its own
// (its own clusters, vectors and weights), at the same m_c and n', and with a third of the
// clusters per channel (the same cluster constants in all).
void CompressBench::channels() {
  const std::size_t Dc = D / 3;
  std::vector<float> channel(P * Dc);
  const auto per_channel = [&](std::size_t m) {
    Point sum{"channels", m, o->main_pca, "iterative", 0, 0, 0, 0, 0};
    double norm = 0;
    for (std::size_t c = 0; c < 3; ++c) {
      for (std::size_t p = 0; p < P; ++p)
        std::copy_n(bake.transfer.data() + p * D + c * Dc, Dc, channel.data() + p * Dc);
      cpca::Options co;
      co.clusters = m;
      co.pca = o->main_pca;
      co.max_iterations = o->max_iterations;
      co.seed = o->seed;
      cpca::Stats st;
      const cpca::Model model = cpca::compress(channel.data(), P, Dc, co, &st);
      sum.storage += cpca::storage_floats(model);
      sum.squared_error += st.squared_error;
      norm += st.data_squared_norm;
      sum.seconds += st.seconds;
      sum.iterations = std::max(sum.iterations, st.iterations);
    }
    sum.relative_error = norm > 0 ? sum.squared_error / norm : 0;
    return sum;
  };
  const Point same = per_channel(o->main_clusters);
  const Point third = per_channel(std::max<std::size_t>(1, o->main_clusters / 3));
  points.push_back(same);
  points.push_back(third);
  std::printf("## Colour channels (m_c = %zu, n' = %d)\n\n", o->main_clusters, o->main_pca);
  std::printf(
      "| channels | clusters per channel | storage floats | relative error | seconds "
      "|\n|---|---:|---:|---:|---:|\n");
  std::printf("| concatenated (shared clusters and weights) | %zu | %.0f | %.4e | %.2f |\n",
              iterative.clusters, iterative.storage, iterative.relative_error, iterative.seconds);
  std::printf("| independent | %zu | %.0f | %.4e | %.2f |\n", same.clusters, same.storage,
              same.relative_error, same.seconds);
  std::printf("| independent | %zu | %.0f | %.4e | %.2f |\n\n", third.clusters, third.storage,
              third.relative_error, third.seconds);
}

// 2c. A per-vertex albedo (docs/bake.md): the transfer compressed without it (what prt compress
// does; the renderer multiplies by alpha_p) against the albedo folded into the points,
// y_p[c] = alpha_p[c] x_p[tc] (three channels unless every albedo is grey), at the same m_c
// and n'. Both errors are of the radiance transfer alpha_p x_p, relative to its squared norm;
// the storage counts the 3 V albedo floats of the unfolded file.
void CompressBench::albedo_fold() {
  const std::size_t C = bake.header.channels, Dc = D / C;
  const std::vector<Eigen::Vector3f>& albedo = bake.mesh.albedo;
  const bool grey = std::all_of(albedo.begin(), albedo.end(), [](const Eigen::Vector3f& a) {
    return a.x() == a.y() && a.y() == a.z();
  });
  const std::size_t FC = grey ? 1 : 3;  // folded channels
  std::vector<float> folded(P * FC * Dc);
  for (std::size_t p = 0; p < P; ++p)
    for (std::size_t c = 0; c < FC; ++c)
      for (std::size_t j = 0; j < Dc; ++j)
        folded[(p * FC + c) * Dc + j] = albedo[p][static_cast<Eigen::Index>(c)] *
                                        bake.transfer[p * D + (C == 3 ? c : 0) * Dc + j];
  cpca::Options co;
  co.clusters = o->main_clusters;
  co.pca = o->main_pca;
  co.max_iterations = o->max_iterations;
  co.seed = o->seed;
  cpca::Stats unfolded_stats, folded_stats;
  const cpca::Model unfolded = compress_bake(bake, co, &unfolded_stats);
  const cpca::Model fold = cpca::compress(folded.data(), P, FC * Dc, co, &folded_stats);
  // Squared radiance-transfer errors of both, and the norm they are relative to.
  double e_unfolded = 0, norm = 0;
  std::vector<float> x(D);
  for (std::size_t p = 0; p < P; ++p) {
    cpca::reconstruct(unfolded, p, x.data());
    for (std::size_t c = 0; c < FC; ++c)
      for (std::size_t j = 0; j < Dc; ++j) {
        const std::size_t at = (C == 3 ? c : 0) * Dc + j;
        const double a = albedo[p][static_cast<Eigen::Index>(c)];
        const double d = a * (double{bake.transfer[p * D + at]} - x[at]);
        e_unfolded += d * d;
        const double y = a * bake.transfer[p * D + at];
        norm += y * y;
      }
  }
  const double e_folded = folded_stats.squared_error;
  const double s_unfolded = cpca::storage_floats(unfolded) + 3.0 * static_cast<double>(P);
  const double s_folded = cpca::storage_floats(fold);
  std::printf("## Per-vertex albedo: folded into the transfer or not (m_c = %zu, n' = %d)\n\n",
              o->main_clusters, o->main_pca);
  std::printf(
      "| transfer | floats per point | storage floats | relative radiance error | seconds "
      "|\n|---|---:|---:|---:|---:|\n");
  std::printf("| without albedo (alpha_p stored per vertex) | %zu | %.0f | %.4e | %.2f |\n", D,
              s_unfolded, norm > 0 ? e_unfolded / norm : 0.0, unfolded_stats.seconds);
  std::printf("| albedo folded in | %zu | %.0f | %.4e | %.2f |\n\n", FC * Dc, s_folded,
              norm > 0 ? e_folded / norm : 0.0, folded_stats.seconds);
}

// 3. Error against storage.
void CompressBench::error_storage() {
  const cpca::Method curve =
      o->curve_method == "static" ? cpca::Method::Static : cpca::Method::Iterative;
  plot::Chart chart;
  chart.title = "CPCA: squared error against storage";
  chart.x_label = "storage (floats)";
  chart.y_label = "total squared error";
  chart.log_x = chart.log_y = true;
  std::printf("## Error against storage (%s%s)\n\n", o->curve_method.c_str(),
              curve == cpca::Method::Iterative
                  ? (", at most " + std::to_string(o->curve_iterations) + " passes").c_str()
                  : "");
  std::printf(
      "| n' | m_c | storage floats | compression | squared error | relative error | "
      "seconds |\n|---:|---:|---:|---:|---:|---:|---:|\n");
  full = uncompressed_floats(P, D);
  for (std::size_t n : pcas) {
    plot::Series s;
    s.label = "n' = " + std::to_string(n);
    for (std::size_t m : clusters) {
      if (m > P) continue;
      const Point p = measure(bake, "curve", m, static_cast<int>(n),
                              n == 0 ? cpca::Method::Vq : curve, o->curve_iterations, o->seed);
      points.push_back(p);
      s.x.push_back(p.storage);
      s.y.push_back(p.squared_error);
      std::printf("| %zu | %zu | %.0f | %.1fx | %.6g | %.4e | %.2f |\n", n, p.clusters, p.storage,
                  full / p.storage, p.squared_error, p.relative_error, p.seconds);
      std::fflush(stdout);
    }
    chart.series.push_back(std::move(s));
  }
  plot::Series raw;
  raw.label = "uncompressed (error 0, drawn at 1e-6 of |data|^2)";
  raw.x = {full};
  // The uncompressed point has zero error, which a log axis cannot show: it is drawn at a
  // floor one millionth of the data's squared norm, and the legend says so.
  raw.y = {1e-6 * iterative.squared_error / std::max(iterative.relative_error, 1e-300)};
  raw.lines = false;
  raw.marker = plot::Marker::Diamond;
  chart.series.push_back(raw);
  png = (std::filesystem::path(o->out_dir) / "cpca_error_storage.png").string();
  plot::write_png(png, chart);
}

// The CSV of every point, and with --json the points on stdout.
void CompressBench::write_outputs() const {
  std::string csv =
      "series,clusters,pca,method,storage_floats,squared_error,relative_error,seconds,"
      "iterations\n";
  for (const Point& p : points) csv += csv_line(p);
  const std::string csv_path = (std::filesystem::path(o->out_dir) / "cpca_tradeoff.csv").string();
  write_file_atomically(csv_path, csv.data(), csv.size());
  std::printf("\nuncompressed: %.0f floats. Wrote %s and %s\n", full, png.c_str(),
              csv_path.c_str());
  if (o->json) {
    nlohmann::json all = nlohmann::json::array();
    for (const Point& p : points)
      all.push_back({{"series", p.series},
                     {"clusters", p.clusters},
                     {"pca", p.pca},
                     {"method", p.method},
                     {"storage_floats", p.storage},
                     {"squared_error", p.squared_error},
                     {"relative_error", p.relative_error},
                     {"seconds", p.seconds},
                     {"iterations", p.iterations}});
    print_json(all);
  }
}

}  // namespace

void register_bench_compress(CLI::App& bench) {
  auto* cmd = bench.add_subcommand(
      "compress",
      "CPCA error against storage, VQ+static PCA against iterative CPCA, and PCA / VQ / CPCA "
      "at equal render cost, on one bake");

  auto o = std::make_shared<CompressBenchOptions>();
  cmd->add_option("BAKE", o->in, "Bake file (.prtb); docs/cpca.md uses the bunny glossy 25 x 25")
      ->required();
  cmd->add_option("--out-dir", o->out_dir,
                  "Directory for cpca_tradeoff.csv and cpca_error_storage.png")
      ->capture_default_str();
  cmd->add_option("--pca-list", o->pcas, "n' of each curve of the error-storage chart")
      ->capture_default_str();
  cmd->add_option("--cluster-list", o->clusters, "m_c along each curve")->capture_default_str();
  cmd->add_option("--curve-method", o->curve_method, "Method for the chart's curves")
      ->check(CLI::IsMember({"static", "iterative"}))
      ->capture_default_str();
  cmd->add_option("--curve-iterations", o->curve_iterations,
                  "Iteration cap for the chart's iterative runs")
      ->capture_default_str();
  cmd->add_option("--clusters", o->main_clusters, "m_c of the main comparison")
      ->capture_default_str();
  cmd->add_option("--pca", o->main_pca, "n' of the main comparison")->capture_default_str();
  cmd->add_option("--max-iterations", o->max_iterations,
                  "Iteration cap of the main comparison's iterative CPCA")
      ->capture_default_str();
  cmd->add_option("--seed", o->seed, "Seed")->capture_default_str();
  cmd->add_flag("--json", o->json, "Print every measured point as JSON on stdout");
  cmd->callback([o] {
    JsonStdout out(o->json);
    CompressBench(*o).run();
  });
}

// ---- prt bench coherence -----------------------------------------------------------------------

void register_bench_coherence(CLI::App& bench) {
  auto* cmd = bench.add_subcommand(
      "coherence",
      "Cluster coherence and superclusters (docs/render.md): one CPCA, then per bound W the "
      "overdraw, triangles drawn, draws and error, with charts against W");
  struct Opts {
    std::string in, out_dir = "out/coherence", per_draw = "auto";
    std::vector<double> bounds = {0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5};
    std::size_t clusters = 256;
    int pca = 8;
    bool json = false;
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("BAKE", o->in, "Bake file (.prtb)")->required();
  cmd->add_option("--clusters", o->clusters, "m_c")->capture_default_str();
  cmd->add_option("--pca", o->pca, "n'")->capture_default_str();
  cmd->add_option("--bounds", o->bounds, "The coherence bounds W to measure")
      ->capture_default_str();
  cmd->add_option("--max-clusters-per-draw", o->per_draw,
                  "Superclusters' budget, as prt compress (auto: a 64 KiB uniform block)")
      ->capture_default_str();
  cmd->add_option("--out-dir", o->out_dir, "Where the charts go (created)")->capture_default_str();
  cmd->add_flag("--json", o->json, "Print every row as JSON on stdout");
  cmd->callback([o] {
    JsonStdout out(o->json);
    for (double w : o->bounds)
      if (!std::isfinite(w) || w < 0)
        throw InputError("--bounds",
                         "every bound must be a finite number >= 0, got " + std::to_string(w));
    cpca::Options co;
    co.clusters = o->clusters;
    co.pca = o->pca;
    cpca::validate_options(co);
    std::size_t per_draw = parse_per_draw(o->per_draw, co.clusters);
    if (per_draw == 0) throw InputError("--max-clusters-per-draw", "needs a budget or 'auto'");
    const BakeFile bake = read_bake(o->in);
    if (bake.header.vertices == 0) throw InputError(o->in, "the bake has no vertices");
    const std::size_t block =
        gl::cluster_block_bytes(o->pca + 1, static_cast<int>(bake.header.rows()));
    per_draw = resolve_per_draw(per_draw, co, bake.header);
    const RunResult base = run(bake, co);
    per_draw = std::min(per_draw, base.model.clusters);
    const std::uint32_t* t = bake.mesh.triangle_indices();
    const std::size_t T = bake.mesh.triangles.size();
    std::printf(
        "# prt bench coherence: %s, %zu vertices, %zu triangles, %zu clusters, n' %d, "
        "CPCA %.2f s; superclusters of at most %zu clusters (%zu bytes each)\n",
        o->in.c_str(), base.model.points, T, base.model.clusters, o->pca, base.stats.seconds,
        per_draw, block);
    std::printf(
        "| W | moved | overdraw | relative error | error rise | superclusters | draws | "
        "triangles drawn | / mesh | coherence s | grouping s |\n");
    std::printf("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    plot::Series per_cluster{"per-cluster loop (overdraw)", {}, {}}, super{"superclusters", {}, {}},
        error{"relative squared error", {}, {}};
    nlohmann::json rows = nlohmann::json::array();
    for (double w : o->bounds) {
      cpca::Model m = base.model;
      const auto t0 = std::chrono::steady_clock::now();
      const cpca::CoherenceStats c =
          cpca::make_coherent(bake.transfer.data(), m, t, T, w, co.threads);
      const auto t1 = std::chrono::steady_clock::now();
      const auto of = cpca::group_superclusters(m.assignment, m.clusters, t, T, per_draw);
      const auto t2 = std::chrono::steady_clock::now();
      const cpca::SuperclusterStats s = cpca::supercluster_stats(m.assignment, of, t, T);
      const double rel = c.error_after / base.stats.data_squared_norm;
      const double cs = std::chrono::duration<double>(t1 - t0).count();
      const double gs = std::chrono::duration<double>(t2 - t1).count();
      std::printf("| %g | %zu | %.4f | %.4e | %+.2f%% | %zu | %zu | %zu | %.4f | %.2f | %.3f |\n",
                  w, c.moved, c.overdraw_after, rel, 100 * c.relative_rise, s.superclusters,
                  s.superclusters + 1, s.triangles_drawn, s.overdraw, cs, gs);
      std::fflush(stdout);
      per_cluster.x.push_back(w);
      per_cluster.y.push_back(c.overdraw_after);
      super.x.push_back(w);
      super.y.push_back(s.overdraw);
      error.x.push_back(w);
      error.y.push_back(rel);
      rows.push_back({{"bound", w},
                      {"moved", c.moved},
                      {"overdraw", c.overdraw_after},
                      {"relative_error", rel},
                      {"relative_rise", c.relative_rise},
                      {"superclusters", s.superclusters},
                      {"draws", s.superclusters + 1},
                      {"triangles_drawn", s.triangles_drawn},
                      {"supercluster_overdraw", s.overdraw},
                      {"coherence_seconds", cs},
                      {"grouping_seconds", gs}});
    }
    std::filesystem::create_directories(o->out_dir);
    const std::string draw_png = o->out_dir + "/coherence_overdraw.png";
    const std::string error_png = o->out_dir + "/coherence_error.png";
    plot::Chart chart;
    chart.title = "Triangles drawn / mesh triangles";
    chart.x_label = "W (allowed relative rise of the squared error)";
    chart.y_label = "triangles drawn / triangles";
    chart.series = {per_cluster, super};
    plot::write_png(draw_png, chart);
    plot::Chart echart;
    echart.title = "CPCA error against W";
    echart.x_label = "W (allowed relative rise of the squared error)";
    echart.y_label = "relative squared error";
    echart.series = {error};
    plot::write_png(error_png, echart);
    std::printf("\nWrote %s and %s\n", draw_png.c_str(), error_png.c_str());
    if (o->json)
      print_json({{"file", o->in},
                  {"clusters", base.model.clusters},
                  {"pca", o->pca},
                  {"max_clusters_per_draw", per_draw},
                  {"rows", rows}});
  });
}

}  // namespace prt::cli

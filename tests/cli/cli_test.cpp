// End-to-end tests of the `prt` executable: exit codes, JSON output, error messages.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <unistd.h>
#include <utility>
#include <vector>

#include "host/io/bake_file.h"
#include "host/core/image.h"
#include "host/io/image_io.h"
#include "host/mesh/mesh_gen.h"
#include "tests/test_mesh.h"
#include "host/io/mesh_file.h"
#include "host/mesh/mesh_io.h"
#include "host/pipeline/bake_auto.h"
#include "render/cpu/tonemap.h"
#include "tests/test_maps.h"

namespace {

namespace fs = std::filesystem;

struct Result {
  int status = -1;
  std::string out, err;
};

fs::path tmp_dir() {
  const char* env = std::getenv("PRT_TEST_TMP");
  fs::path dir = fs::path(env ? env : fs::temp_directory_path().string()) / "cli_test";
  fs::create_directories(dir);
  return dir;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Runs `prt ARGS`, capturing stdout and stderr separately.
Result run(const std::string& args) {
  static int counter = 0;
  // The pid keeps names apart when ctest runs several cases of this binary at once.
  const fs::path err_file =
      tmp_dir() / ("stderr_" + std::to_string(getpid()) + "_" + std::to_string(counter++) + ".txt");
  const std::string cmd = std::string(PRT_EXE) + " " + args + " 2>" + err_file.string();
  Result r;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.out.append(buf.data(), n);
  const int status = pclose(pipe);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = slurp(err_file);
  return r;
}

nlohmann::json parse(const Result& r) {
  try {
    return nlohmann::json::parse(r.out);
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not JSON: " << e.what() << "\nstdout:\n" << r.out << "\nstderr:\n" << r.err;
    return {};
  }
}

std::string write_file(const std::string& name, const std::string& text) {
  const fs::path p = tmp_dir() / name;
  std::ofstream(p) << text;
  return p.string();
}

TEST(Cli, HelpListsSubcommands) {
  const Result r = run("--help");
  EXPECT_EQ(r.status, 0);
  for (const char* sub : {"demo", "mesh", "devices", "env", "sh"})
    EXPECT_NE(r.out.find(sub), std::string::npos) << sub;
}

TEST(Cli, NoSubcommandIsAnError) { EXPECT_NE(run("").status, 0); }

// The error contract: every error is "prt: error: ..." on stderr with exit status 1, the
// parser's own errors included; a value CLI11 would convert silently is refused by name.
TEST(CliErrors, UnknownCommandAndParserErrorsUseTheErrorFormat) {
  const Result unknown = run("frobnicate");
  EXPECT_EQ(unknown.status, 1);
  EXPECT_EQ(unknown.err.rfind("prt: error: unknown command 'frobnicate'", 0), 0u) << unknown.err;
  EXPECT_NE(unknown.err.find("bake"), std::string::npos) << unknown.err;
  const Result missing = run("bake");
  EXPECT_EQ(missing.status, 1);
  EXPECT_EQ(missing.err.rfind("prt: error: ", 0), 0u) << missing.err;
  const Result bad_flag = run("devices --frobnicate");
  EXPECT_EQ(bad_flag.status, 1);
  EXPECT_EQ(bad_flag.err.rfind("prt: error: ", 0), 0u) << bad_flag.err;
  EXPECT_EQ(run("--version").status, 0);
  EXPECT_EQ(run("bake --help").status, 0);
}

TEST(CliErrors, NegativeEmptyAndNonFiniteNumbersAreRefusedByName) {
  const struct {
    const char* args;
    const char* message;
  } cases[] = {
      {"reference x.cpca --samples -1", "prt: error: --samples: must not be negative, got -1"},
      {"bake x.obj -o x.prtb --seed -1", "prt: error: --seed: must not be negative, got -1"},
      {"compress x.prtb -o x.cpca --pca ''", "prt: error: --pca: needs a number"},
      {"render x.cpca -o x.png --exposure nan", "prt: error: --exposure: must be a finite number"},
      {"render x.cpca -o x.png --exposure 1e999",
       "prt: error: --exposure: must be a finite number"},
  };
  for (const auto& c : cases) {
    const Result r = run(c.args);
    EXPECT_EQ(r.status, 1) << c.args;
    EXPECT_EQ(r.err.rfind(c.message, 0), 0u) << c.args << "\n" << r.err;
  }
}

// Outputs are checked before the work starts: the extension, not an input, a directory that
// exists; a refused output leaves the input as it was.
TEST(CliErrors, OutputsAreCheckedBeforeTheWork) {
  const std::string mesh =
      (tmp_dir() / ("out_check_" + std::to_string(getpid()) + ".obj")).string();
  ASSERT_EQ(run("mesh generate torus -o " + mesh).status, 0);
  const std::string before = slurp(mesh);
  const struct {
    std::string args, message;
  } cases[] = {
      {"mesh subdivide " + mesh + " -o " + mesh + " --to 100",
       "prt: error: --output: '" + mesh + "' is the input file"},
      {"bake " + mesh + " -o " + mesh,
       "prt: error: --output: '" + mesh + "' must end in .prtb or .cpca"},
      {"compress x.prtb -o x.prtb", "prt: error: --output: 'x.prtb' must end in .cpca"},
      {"render x.cpca -o x.jpg", "prt: error: --output: 'x.jpg' must end in .png"},
      {"bake " + mesh + " -o /no/such/dir/x.prtb",
       "prt: error: /no/such/dir/x.prtb: the directory /no/such/dir does not exist"},
  };
  for (const auto& c : cases) {
    const Result r = run(c.args);
    EXPECT_EQ(r.status, 1) << c.args;
    EXPECT_EQ(r.err.rfind(c.message, 0), 0u) << c.args << "\n" << r.err;
  }
  EXPECT_EQ(slurp(mesh), before);
  fs::remove(mesh);
}

// A job whose estimated peak exceeds --memory-limit is refused before it starts, with both
// figures, and writes nothing; a size that is not one is refused by name before any work.
TEST(CliErrors, JobsThatDoNotFitTheMemoryLimitAreRefusedBeforeTheyStart) {
  const std::string tag = std::to_string(getpid());
  const std::string mesh = (tmp_dir() / ("fit_" + tag + ".obj")).string();
  const std::string prtb = (tmp_dir() / ("fit_" + tag + ".prtb")).string();
  const std::string cpca = (tmp_dir() / ("fit_" + tag + ".cpca")).string();
  ASSERT_EQ(run("mesh generate sphere -o " + mesh).status, 0);
  Result r = run("bake " + mesh + " -o " + prtb + " --rays 8 -q --memory-limit 20M");
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.err.rfind("prt: error: --memory-limit: the bake needs about ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("but 20 MiB are available (--memory-limit)"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(prtb));
  for (const char* bad : {"-1", "1.5G", "12X", "''"}) {
    r = run("bake " + mesh + " -o " + prtb + " --rays 8 -q --memory-limit " + bad);
    EXPECT_EQ(r.status, 1) << bad;
    EXPECT_NE(r.err.find("--memory-limit: needs a size in bytes"), std::string::npos) << r.err;
  }
  r = run("bake " + mesh + " -o " + prtb + " --rays 8 -q --json --memory-limit 4G");
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = parse(r);
  EXPECT_GT(j["estimated_peak_bytes"].get<double>(), 0.5 * j["peak_memory_bytes"].get<double>());
  EXPECT_LT(j["estimated_peak_bytes"].get<double>(), 2.0 * j["peak_memory_bytes"].get<double>());
  r = run("compress " + prtb + " -o " + cpca + " --clusters 4 --pca 2 -q --memory-limit 1M");
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.err.rfind("prt: error: --memory-limit: the compression needs about ", 0), 0u)
      << r.err;
  EXPECT_FALSE(fs::exists(cpca));
  fs::remove(mesh);
  fs::remove(prtb);
}

// A FIFO given as an input is refused at once instead of blocking the read.
TEST(CliErrors, AFifoInputIsRefusedWithoutBlocking) {
  const fs::path fifo = tmp_dir() / ("fifo_" + std::to_string(getpid()) + ".obj");
  fs::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const Result mesh = run("mesh info " + fifo.string());
  EXPECT_EQ(mesh.status, 1);
  EXPECT_NE(mesh.err.find("not a regular file"), std::string::npos) << mesh.err;
  const Result env = run("env info " + fifo.string());
  EXPECT_EQ(env.status, 1);
  EXPECT_NE(env.err.find("not a regular file"), std::string::npos) << env.err;
  fs::remove(fifo);
}

// --quiet hides progress and status, never a warning.
TEST(CliErrors, QuietKeepsWarnings) {
  const std::string open_mesh = write_file("quiet_open_" + std::to_string(getpid()) + ".obj",
                                           "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  const std::string out = (tmp_dir() / ("quiet_" + std::to_string(getpid()) + ".prtb")).string();
  const Result r = run("bake " + open_mesh + " -o " + out + " --rays 4 --order 2 -q");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("warning: the mesh is open"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("vertices, "), std::string::npos) << r.err;  // no progress bar
  fs::remove(out);
}

// An open mesh whose faces face inward is warned about (the volume test sees only closed
// meshes); --flip turns it and the warning goes.
TEST(CliErrors, InwardOpenMeshesAreWarnedAndFlipTurnsThem) {
  // More than a hemisphere: from inside, a ray through a shallower cap's centre escapes.
  const prt::Mesh cap = prt::test::sphere_cap(2, -0.6f, /*reversed=*/true);
  const std::string mesh = (tmp_dir() / ("inward_" + std::to_string(getpid()) + ".obj")).string();
  const std::string out = (tmp_dir() / ("inward_" + std::to_string(getpid()) + ".prtb")).string();
  prt::save_mesh(mesh, cap);
  Result r = run("bake " + mesh + " -o " + out + " --rays 4 --order 2 -q --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("the faces may face inward"), std::string::npos) << r.err;
  EXPECT_NE(parse(r)["warnings"].dump().find("--flip"), std::string::npos);
  r = run("bake " + mesh + " -o " + out + " --rays 4 --order 2 -q --flip");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err.find("face inward"), std::string::npos) << r.err;
  fs::remove(mesh);
  fs::remove(out);
}

TEST(Cli, GenerateThenInfo) {
  const std::string path = (tmp_dir() / "sphere.obj").string();
  ASSERT_EQ(run("mesh generate sphere -o " + path).status, 0);
  const Result r = run("mesh info " + path + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  EXPECT_GT(j["vertices"].get<int>(), 100);
  EXPECT_FALSE(j["validation"]["fatal"].get<bool>());
  EXPECT_TRUE(j["validation"]["issues"].empty()) << j.dump();
  EXPECT_NEAR(j["bounds"]["diagonal"].get<double>(), 2.0 * std::sqrt(3.0), 0.1);
}

TEST(Cli, UnknownGeneratedKindIsAnError) {
  const Result r = run("mesh generate teapot -o " + (tmp_dir() / "x.obj").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("teapot"), std::string::npos) << r.err;
}

TEST(Cli, MissingMeshNamesTheFile) {
  const Result r = run("mesh info /nonexistent/dir/missing.obj");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("missing.obj"), std::string::npos) << r.err;
}

TEST(Cli, NanCoordinatesAreFatal) {
  const std::string path = write_file("nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n");
  const Result r = run("mesh info " + path);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("nan.obj"), std::string::npos) << r.err;
}

TEST(Cli, OpenMeshWarningsAreReportedNotFatal) {
  // A single triangle: an open mesh with three boundary edges.
  const std::string path = write_file("tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  const Result r = run("mesh info " + path + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  EXPECT_EQ(j["triangles"].get<int>(), 1);
  EXPECT_FALSE(j["validation"]["issues"].empty());
}

TEST(Cli, SubdivideReachesTarget) {
  const std::string in = (tmp_dir() / "torus.obj").string();
  const std::string out = (tmp_dir() / "torus_dense.ply").string();
  ASSERT_EQ(run("mesh generate torus -o " + in).status, 0);
  for (const char* scheme : {"loop", "butterfly"}) {
    const Result r =
        run("mesh subdivide " + in + " -o " + out + " --to 5000 --scheme " + scheme + " --json");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_GE(parse(r)["vertices"].get<int>(), 5000) << scheme;
    const auto info = parse(run("mesh info " + out + " --json"));
    EXPECT_GE(info["vertices"].get<int>(), 5000) << scheme;
  }
}

TEST(Cli, ImpossibleOptionsAreRejected) {
  EXPECT_NE(run("mesh subdivide a.obj -o b.obj --to -5").status, 0);
  EXPECT_NE(run("mesh subdivide a.obj -o b.obj --scheme cubic").status, 0);
  EXPECT_NE(run("sh check --orders 0").status, 0);
}

TEST(Cli, DevicesListsPocl) {
  const Result r = run("devices --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  ASSERT_TRUE(j.is_array());
  ASSERT_FALSE(j.empty()) << "no OpenCL device: CI needs PoCL (pocl-opencl-icd)";
  EXPECT_GT(j[0]["compute_units"].get<int>(), 0);
}

TEST(Cli, UnknownDeviceListsAvailable) {
  const std::string mesh = (tmp_dir() / "box.obj").string();
  ASSERT_EQ(run("mesh generate box -o " + mesh).status, 0);
  const Result r = run("demo --mesh " + mesh + " --device no-such-device --out-dir " +
                       (tmp_dir() / "demo_bad").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("no-such-device"), std::string::npos) << r.err;
}

TEST(Cli, ShCheckReportsSmallErrors) {
  const Result r = run("sh check --orders 10 --gram-max-order 4 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  EXPECT_LT(j["orders"][0]["orthonormality_error"].get<double>(), 1e-12);
  EXPECT_LT(j["orders"][0]["rotation_error"].get<double>(), 1e-10);
  EXPECT_EQ(j["hemisphere_gram"].size(), 4u);
}

TEST(Cli, EnvInfoProjectsConstantMap) {
  prt::Image img;
  img.width = 64;
  img.height = 32;
  img.rgb.assign(3 * 64 * 32, 0.0f);
  for (int i = 0; i < 64 * 32; ++i) {
    img.rgb[3 * i] = 1.0f;
    img.rgb[3 * i + 1] = 0.5f;
    img.rgb[3 * i + 2] = 0.25f;
  }
  const std::string path = (tmp_dir() / "constant.exr").string();
  prt::write_exr(path, img);
  const Result r = run("env info " + path + " --order 3 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  // Mean radiance of a constant map is the constant (values are exact in half precision).
  EXPECT_NEAR(j["mean_radiance"][0].get<double>(), 1.0, 1e-9);
  EXPECT_NEAR(j["mean_radiance"][1].get<double>(), 0.5, 1e-9);
  EXPECT_NEAR(j["mean_radiance"][2].get<double>(), 0.25, 1e-9);
  EXPECT_EQ(j["coefficients"].size(), 9u);
}

// prt env info validates a map as every other reader does (lighting::load_environment): a map
// that render and --auto refuse is refused here too.
TEST(Cli, EnvInfoRefusesWhatTheRenderersRefuse) {
  prt::Image square;
  square.width = square.height = 16;
  square.rgb.assign(3 * 16 * 16, 1.0f);
  const std::string path = (tmp_dir() / ("square_" + std::to_string(getpid()) + ".exr")).string();
  prt::write_exr(path, square);
  const Result r = run("env info " + path);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("not an equirectangular map"), std::string::npos) << r.err;
  fs::remove(path);
}

TEST(Cli, EnvInfoRejectsGarbage) {
  const std::string path = write_file("garbage.exr", "this is not an image");
  const Result r = run("env info " + path);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("garbage.exr"), std::string::npos) << r.err;
}

TEST(Cli, DemoRunsOnAGivenMesh) {
  const std::string mesh = (tmp_dir() / "demo_sphere.obj").string();
  ASSERT_EQ(run("mesh generate sphere -o " + mesh).status, 0);
  const std::string out_dir = (tmp_dir() / "demo").string();
  const Result r =
      run("demo --mesh " + mesh +
          " --subdivide-to 3000 --rays 32 --device pthread --json --out-dir " + out_dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  EXPECT_GE(j["vertices"].get<int>(), 3000);
  EXPECT_TRUE(j["sh_kernel"]["agree"].get<bool>()) << j.dump(2);
  EXPECT_TRUE(fs::exists(j["mesh_output"].get<std::string>()));
  EXPECT_EQ(j["orthonormality"].size(), 3u);
  // Both bakes are compressed into the files the renderer reads.
  ASSERT_EQ(j["bakes"].size(), 2u);
  for (const auto& b : j["bakes"]) {
    EXPECT_TRUE(fs::exists(b["compressed"]["output"].get<std::string>())) << b.dump(2);
    EXPECT_LT(b["compressed"]["relative_error"].get<double>(), 0.05) << b.dump(2);
  }
  // Then pictures of both (ctest runs under Xvfb), and no viewer: --json never opens it.
  // Diffuse, glossy and glossy with the light turned (640 wide each), clusters and error (960),
  // and the showcase: the first three side by side.
  ASSERT_EQ(j["pictures"].size(), 6u) << j.dump(2);
  const int widths[] = {640, 640, 640, 960, 960, 1920};
  for (std::size_t i = 0; i < 6; ++i) {
    const auto image = prt::render::read_png(j["pictures"][i]["output"].get<std::string>());
    EXPECT_EQ(image.width, widths[i]) << i;
  }
  EXPECT_EQ(j["pictures"][5]["mode"], "showcase");
  EXPECT_NE(j["pictures"][5]["environment"].get<std::string>().find("forest_256.exr"),
            std::string::npos);
  // Progress on stderr: every step, and the bakes with the time left.
  for (const char* line : {"demo: step 1/6, scene", "demo: step 5/6, bake and compression",
                           "demo: step 6/6, pictures", "demo: bake glossy", "ETA", "demo: done in"})
    EXPECT_NE(r.err.find(line), std::string::npos) << line << "\n" << r.err;
}

// ---- prt bake / info / export ----

std::string generated(const std::string& kind) {
  const std::string path = (tmp_dir() / (kind + "_bake_input.obj")).string();
  if (!fs::exists(path)) {
    EXPECT_EQ(run("mesh generate " + kind + " -o " + path).status, 0);
  }
  return path;
}

TEST(CliBake, DiffuseBakeSummaryAndInfo) {
  const std::string mesh = generated("plane_occluder");
  const std::string out = (tmp_dir() / "po.prtb").string();
  const Result r =
      run("bake " + mesh + " -o " + out + " --order 3 --rays 64 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  for (const char* key : {"vertices", "rays", "seconds", "rays_per_second", "devices",
                          "ray_seconds", "integrate_seconds"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["rays"].get<long>(), j["vertices"].get<long>() * 64);
  const auto info = parse(run("info " + out + " --json"));
  EXPECT_EQ(info.dump().find("diffuse") != std::string::npos, true) << info.dump();
}

TEST(CliBake, NarrowLobeWarnsAndStillBakes) {
  const std::string out = (tmp_dir() / "narrow.prtb").string();
  Result r = run("bake " + generated("sphere") + " -o " + out +
                 " --kind exit --order 3 --material phong:10000 --rays 16 --device pthread "
                 "--json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  auto j = parse(r);
  ASSERT_EQ(j["warnings"].size(), 1u) << j.dump(2);
  EXPECT_NE(j["warnings"][0].get<std::string>().find("phong:10000"), std::string::npos);
  EXPECT_NE(r.err.find("warning: --material"), std::string::npos) << r.err;
  // A lobe the order holds: no warning.
  r = run("bake " + generated("sphere") + " -o " + out +
          " --kind exit --order 3 --material phong:1 --rays 16 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(parse(r)["warnings"].size(), 0u);
}

TEST(CliBench, TradeoffQuickWritesCsvChartsAndReport) {
  const std::string mesh = generated("plane_occluder");
  const std::string dir = (tmp_dir() / "tradeoff").string();
  const Result r = run("bench tradeoff " + mesh +
                       " --quick --subdivide-to 0 --vertices 8 "
                       "--reference-samples 256 --device pthread --out-dir " +
                       dir + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  ASSERT_GE(j["points"].size(), 10u);
  bool any_front = false;
  for (const auto& p : j["points"]) {
    const double e = p["relative_error"].get<double>();
    EXPECT_TRUE(std::isfinite(e) && e >= 0) << p.dump();
    any_front = any_front || p["pareto"].get<bool>();
    // ctest runs under Xvfb, so every CPCA point has its frame time.
    if (p["sweep"] == "cpca") {
      ASSERT_TRUE(p["frame_ms"].is_number()) << p.dump();
      EXPECT_GT(p["frame_ms"].get<double>(), 0.0);
    }
  }
  EXPECT_TRUE(any_front);
  for (const char* f : {"tradeoff.csv", "tradeoff.md", "tradeoff_diffuse.png",
                        "tradeoff_glossy.png", "tradeoff_cpca.png"})
    EXPECT_TRUE(fs::exists(fs::path(dir) / f)) << f;
  EXPECT_NE(slurp(fs::path(dir) / "tradeoff.md").find("on the front"), std::string::npos);
}

TEST(CliBake, SameSeedSameFile) {
  const std::string mesh = generated("torus");
  const std::string a = (tmp_dir() / "seed_a.prtb").string();
  const std::string b = (tmp_dir() / "seed_b.prtb").string();
  const std::string opts = " --order 2 --rays 32 --device pthread --quiet --seed 9";
  ASSERT_EQ(run("bake " + mesh + " -o " + a + opts).status, 0);
  ASSERT_EQ(run("bake " + mesh + " -o " + b + opts).status, 0);
  EXPECT_EQ(slurp(a), slurp(b));
}

TEST(CliBake, ImpossibleOptionsNameTheOption) {
  const std::string mesh = generated("box");
  const std::string out = (tmp_dir() / "never.prtb").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--order 0", "--order"},
      {"--rays -4", "--rays"},
      {"--material blinn:3", "--material"},
      {"--material phong:-2", "--material"},
      {"--albedo 2,0,0", "--albedo"},
      {"--kind exit --order 12", "--order"}};
  for (const auto& [args, option] : cases) {
    const Result r = run("bake " + mesh + " -o " + out + " --quiet " + args);
    EXPECT_NE(r.status, 0) << args;
    EXPECT_NE(r.err.find(option), std::string::npos) << args << ": " << r.err;
  }
  EXPECT_FALSE(fs::exists(out));
}

TEST(CliSubsurface, BakesAPresetAndRecordsTheMedium) {
  const std::string mesh = generated("sphere");
  const std::string out = (tmp_dir() / "marble.prtb").string();
  // The unit sphere as a 200 mm ball: 0.01 units per mm.
  const Result r = run("bake " + mesh + " -o " + out +
                       " --material subsurface:marble --scale 0.01 --order 3 --rays 32 "
                       "--device pthread");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("dipole"), std::string::npos) << r.err;  // the gather's progress
  const auto info = parse(run("info " + out + " --json"));
  const std::string dump = info.dump();
  EXPECT_NE(dump.find("subsurface:219,262,300,0.21"), std::string::npos) << dump;
  EXPECT_NE(dump.find("\"channels\":3"), std::string::npos) << dump;
}

TEST(CliSubsurface, BadInputNamesTheOptionAndWritesNothing) {
  const std::string mesh = generated("sphere");
  const std::string out = (tmp_dir() / "never_ss.prtb").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--material subsurface:jade", "--material: unknown subsurface preset 'jade'"},
      {"--material subsurface:marble --scale 0", "--scale"},
      {"--material subsurface:marble --scale nan", "--scale"},
      {"--material subsurface:1,-1,1.3", "sigma_a (red) must be finite and > 0, got -1"},
      {"--material subsurface:0,1,1.3", "sigma_s' (red) must be finite and > 0, got 0"},
      {"--material subsurface:1,0.1,1", "eta must be in (1, 3], got 1"},
      {"--material subsurface:1,0.1,3.5", "got 3.5"},
      {"--material subsurface:marble --albedo 0.5", "--albedo"},
      {"--material lambert --scale 2", "--scale"},
      {"--material subsurface:1,0.1,1.3 --scale 2", "--scale"},
      {"--material subsurface:marble --kind incident", "--kind"},
      {"--material subsurface:marble+phong:8", "--kind"},
      {"--material subsurface:marble --kind exit", "--kind"}};
  for (const auto& [args, needle] : cases) {
    const Result r = run("bake " + mesh + " -o " + out + " --quiet --device pthread " + args);
    EXPECT_NE(r.status, 0) << args;
    EXPECT_NE(r.err.find(needle), std::string::npos) << args << ": " << r.err;
  }
  EXPECT_FALSE(fs::exists(out));
}

TEST(CliSubsurface, MediumScaleFarFromTheMeshIsToldAndAutoBakesLambert) {
  const std::string mesh = generated("sphere");
  const std::string out = (tmp_dir() / "scale_ss.prtb").string();
  const std::string base = "bake " + mesh + " -o " + out + " --device pthread --quiet ";
  Result r = run(base + "--material subsurface:1e6,1e4,1.3 --order 2 --rays 16");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("warning: --material: the medium's light leaves within"), std::string::npos)
      << r.err;
  r = run(base + "--material subsurface:0.01,0.001,1.3 --order 2 --rays 16");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("beyond the mesh's extent"), std::string::npos) << r.err;
  r = run("bake " + mesh + " -o " + out +
          " --device pthread --auto --target-error 0.2 --no-check --json "
          "--material subsurface:1e6,1e4,1.3");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  bool told = false;
  for (const auto& c : j["auto"]["choices"])
    told |= c["option"] == "--material" &&
            c["value"].get<std::string>().rfind("lambert, albedo", 0) == 0 &&
            c["reason"].get<std::string>().find("effectively Lambert") != std::string::npos;
  EXPECT_TRUE(told) << r.out;
  const auto info = parse(run("info " + out + " --json"));
  EXPECT_NE(info.dump().find("\"material\":\"lambert\""), std::string::npos) << info.dump();
}

TEST(CliBake, InvalidMeshStopsBeforeWork) {
  const std::string mesh = write_file("bake_nan.obj", "v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n");
  const std::string out = (tmp_dir() / "bad_mesh.prtb").string();
  const Result r = run("bake " + mesh + " -o " + out + " --quiet");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("bake_nan.obj"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
}

// --albedo-from: the file's colours by default (printed, recorded in the header, stored per
// vertex), none on request or with an explicit --albedo; bad colour input names the file and
// writes nothing.
TEST(CliBake, AlbedoFromTheFilesColours) {
  const std::string mesh =
      write_file("coloured.obj",
                 "v 0 0 0 0.5 0.25 0.125\nv 1 0 0 0.5 0.25 0.125\nv 0 1 0 0.5 0.25 0.125\n"
                 "v 1 1 0.5 0.5 0.25 0.125\nf 1 2 3\nf 2 4 3\n");
  const std::string out = (tmp_dir() / "coloured.prtb").string();
  const Result r = run("bake " + mesh + " -o " + out + " --order 2 --rays 16 --device pthread");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("albedo: vertex colours (float, linear)"), std::string::npos) << r.err;
  const prt::BakeFile f = prt::read_bake(out);
  EXPECT_TRUE(f.header.albedo);
  ASSERT_EQ(f.mesh.albedo.size(), 4u);
  EXPECT_EQ(f.mesh.albedo[3], Eigen::Vector3f(0.5f, 0.25f, 0.125f));
  EXPECT_NE(f.header.options_json.find("\"albedo_from\":\"vertex colours"), std::string::npos);
  for (const char* none : {"--albedo-from none", "--albedo 0.5"}) {
    ASSERT_EQ(
        run("bake " + mesh + " -o " + out + " --order 2 --rays 16 --device pthread -q " + none)
            .status,
        0);
    EXPECT_FALSE(prt::read_bake(out).header.albedo) << none;
  }
  const Result both =
      run("bake " + mesh + " -o " + out + " --albedo 0.5 --albedo-from vertex-colours");
  EXPECT_EQ(both.status, 1);
  EXPECT_NE(both.err.find("--albedo: gives the whole mesh one albedo"), std::string::npos)
      << both.err;
  const std::string bad =
      write_file("bright.obj", "v 0 0 0 0.5 0.5 0.5\nv 1 0 0 3 0 0\nv 0 1 0 0 0 0\nf 1 2 3\n");
  const std::string none_out = (tmp_dir() / "bright.prtb").string();
  fs::remove(none_out);
  const Result r2 = run("bake " + bad + " -o " + none_out + " -q");
  EXPECT_EQ(r2.status, 1);
  EXPECT_NE(r2.err.find("bright.obj: vertex 1's colour is outside [0, 1]"), std::string::npos)
      << r2.err;
  const Result r3 = run("bake " + mesh + " -o " + none_out +
                        " -q --albedo-from texture:" + (tmp_dir() / "no-such.png").string());
  EXPECT_EQ(r3.status, 1);
  EXPECT_NE(r3.err.find("coloured.obj: a texture needs texture coordinates"), std::string::npos)
      << r3.err;
  const Result r4 = run("bake " + mesh + " -o " + none_out + " -q --subdivide-to 100");
  EXPECT_EQ(r4.status, 1);
  EXPECT_NE(r4.err.find("--subdivide-to: the mesh has a per-vertex albedo"), std::string::npos)
      << r4.err;
  EXPECT_FALSE(fs::exists(none_out));
}

TEST(CliBake, FailedBakeKeepsTheOldFile) {
  const std::string mesh = generated("sphere");
  const std::string out = (tmp_dir() / "keep.prtb").string();
  ASSERT_EQ(
      run("bake " + mesh + " -o " + out + " --order 2 --rays 16 --device pthread --quiet").status,
      0);
  const std::string before = slurp(out);
  EXPECT_NE(run("bake " + mesh + " -o " + out + " --device no-such-device --quiet").status, 0);
  EXPECT_EQ(slurp(out), before);
}

TEST(CliBake, ExportNpy) {
  const std::string mesh = generated("sphere");
  const std::string out = (tmp_dir() / "export.prtb").string();
  const std::string dir = (tmp_dir() / "npy").string();
  ASSERT_EQ(run("bake " + mesh + " -o " + out +
                " --kind exit --material phong:8 --order 2 --rays 16 --device pthread --quiet")
                .status,
            0);
  const Result r = run("export " + out + " --npy " + dir);
  ASSERT_EQ(r.status, 0) << r.err;
  for (const char* name : {"positions.npy", "normals.npy", "indices.npy", "transfer.npy"})
    EXPECT_TRUE(fs::exists(fs::path(dir) / name)) << name;
}

TEST(CliBake, TruncatedBakeFileIsAClearError) {
  const std::string mesh = generated("sphere");
  const std::string out = (tmp_dir() / "trunc.prtb").string();
  ASSERT_EQ(
      run("bake " + mesh + " -o " + out + " --order 2 --rays 16 --device pthread --quiet").status,
      0);
  const std::string bytes = slurp(out);
  const std::string cut = (tmp_dir() / "cut.prtb").string();
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  const Result r = run("info " + cut);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("cut.prtb"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("truncated"), std::string::npos) << r.err;
}

// ---- prt compress / info / export on .cpca ----

// A small bake shared by the compress tests (made once per test binary run).
std::string small_bake(const std::string& name, const std::string& options) {
  const std::string out = (tmp_dir() / name).string();
  if (!fs::exists(out)) {
    const Result r = run("bake " + generated("torus") + " -o " + out + " " + options +
                         " --rays 32 --device pthread --quiet");
    EXPECT_EQ(r.status, 0) << r.err;
  }
  return out;
}

TEST(CliCompress, SummaryJsonMatchesInfo) {
  const std::string bake = small_bake("cpca_in.prtb", "--order 3");
  const std::string out = (tmp_dir() / "c.cpca").string();
  const Result r = run("compress " + bake + " -o " + out + " --clusters 8 --pca 2 --json -q");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  for (const char* key : {"clusters", "pca", "method", "squared_error", "relative_error", "seconds",
                          "iterations", "compression_ratio"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["clusters"].get<int>(), 8);
  EXPECT_EQ(j["pca"].get<int>(), 2);
  EXPECT_EQ(j["method"].get<std::string>(), "iterative");
  EXPECT_GT(j["relative_error"].get<double>(), 0.0);
  EXPECT_LT(j["relative_error"].get<double>(), 1.0);
  const Result ir = run("info " + out + " --json");
  ASSERT_EQ(ir.status, 0) << ir.err;
  const auto info = parse(ir);
  EXPECT_EQ(info["format"].get<std::string>(), "cpca");
  EXPECT_EQ(info["clusters"].get<int>(), 8);
  EXPECT_DOUBLE_EQ(info["relative_error"].get<double>(), j["relative_error"].get<double>());
  EXPECT_DOUBLE_EQ(info["squared_error"].get<double>(), j["squared_error"].get<double>());
  EXPECT_NEAR(info["vertex_error_sum"].get<double>(), info["squared_error"].get<double>(),
              1e-4 * info["squared_error"].get<double>());
  EXPECT_GT(info["compression_ratio"].get<double>(), 1.0);
  // The text form names the method and the error.
  const Result text = run("info " + out);
  EXPECT_NE(text.out.find("iterative"), std::string::npos) << text.out;
}

TEST(CliCompress, ProgressGoesToStderrWithTheTimeLeft) {
  const std::string bake = small_bake("cpca_in.prtb", "--order 3");
  const std::string out = (tmp_dir() / "progress.cpca").string();
  const Result r = run("compress " + bake + " -o " + out + " --clusters 8 --pca 2 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("compress: lbg      2/8"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(", ETA "), std::string::npos) << r.err;
  EXPECT_TRUE(nlohmann::json::accept(r.out)) << r.out;  // results alone on stdout
}

TEST(CliCompress, MoreVectorsLessError) {
  const std::string bake = small_bake("cpca_in.prtb", "--order 3");
  double previous = 2;
  for (int pca : {0, 1, 3}) {
    const std::string out = (tmp_dir() / ("n" + std::to_string(pca) + ".cpca")).string();
    const auto j = parse(run("compress " + bake + " -o " + out + " --clusters 4 --pca " +
                             std::to_string(pca) + " --method static --json -q"));
    const double e = j["relative_error"].get<double>();
    EXPECT_LE(e, previous) << "n' " << pca;
    previous = e;
  }
}

// Three colour channels are one point per vertex (docs/cpca.md): the model's dimension is
// channels x rows x cols and the error is measured over all three.
TEST(CliCompress, ThreeChannelBake) {
  const std::string bake =
      small_bake("cpca_rgb.prtb", "--order 3 --albedo 0.9,0.5,0.2 --bounces 1");
  const auto info_bake = parse(run("info " + bake + " --json"));
  ASSERT_EQ(info_bake["channels"].get<int>(), 3);
  const std::string out = (tmp_dir() / "rgb.cpca").string();
  const Result r = run("compress " + bake + " -o " + out + " --clusters 8 --pca 2 --json -q");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  EXPECT_EQ(j["dims"].get<int>(), 3 * 9);
  EXPECT_GT(j["relative_error"].get<double>(), 0.0);
  EXPECT_LT(j["relative_error"].get<double>(), 0.05);
  const auto info = parse(run("info " + out + " --json"));
  EXPECT_EQ(info["channels"].get<int>(), 3);
  EXPECT_EQ(info["dims"].get<int>(), 27);
}

TEST(CliCompress, AdaptiveReportsPerClusterCounts) {
  const std::string bake =
      small_bake("cpca_glossy.prtb", "--order 2 --kind exit --material phong:8");
  const std::string out = (tmp_dir() / "adaptive.cpca").string();
  const Result r =
      run("compress " + bake + " -o " + out + " --clusters 6 --pca 2 --adaptive --json -q");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  ASSERT_TRUE(j["pca"].is_array()) << j.dump(2);
  EXPECT_EQ(j["pca"].size(), j["clusters"].get<std::size_t>());
  EXPECT_LE(j["average_pca"].get<double>(), 2.0 + 1e-9);
  const auto info = parse(run("info " + out + " --json"));
  EXPECT_TRUE(info["adaptive"].get<bool>());
  EXPECT_EQ(info["pca"], j["pca"]);
}

TEST(CliCompress, ImpossibleOptionsNameTheOption) {
  const std::string bake = small_bake("cpca_in.prtb", "--order 3");
  const std::string out = (tmp_dir() / "never.cpca").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--clusters 0", "--clusters"},
      {"--pca -1", "--pca"},
      {"--target-error 2 --adaptive", "--target-error"},
      {"--method pca", "--method"},
      {"--max-iterations -3", "--max-iterations"}};
  for (const auto& [args, option] : cases) {
    const Result r = run("compress " + bake + " -o " + out + " -q " + args);
    EXPECT_NE(r.status, 0) << args;
    EXPECT_NE(r.err.find(option), std::string::npos) << args << ": " << r.err;
  }
  EXPECT_FALSE(fs::exists(out));
}

// Section 5: --coherence and --max-clusters-per-draw, their figures in the summary and in
// prt info, the supercluster mode drawing the stored grouping, and their impossible values.
TEST(CliCompress, CoherenceAndSuperclusters) {
  const std::string bake =
      small_bake("cpca_glossy.prtb", "--order 2 --kind exit --material phong:8");
  const std::string out = (tmp_dir() / "super.cpca").string();
  const Result r =
      run("compress " + bake + " -o " + out +
          " --clusters 12 --pca 2 --coherence 0.1 --max-clusters-per-draw 4 --json -q");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  const auto& c = j["coherence"];
  EXPECT_EQ(c["bound"].get<double>(), 0.1);
  EXPECT_LE(c["squared_error_after"].get<double>(),
            1.1 * c["squared_error_before"].get<double>() * (1 + 1e-12));
  EXPECT_LE(c["overdraw_after"].get<double>(), c["overdraw_before"].get<double>());
  EXPECT_DOUBLE_EQ(j["squared_error"].get<double>(), c["squared_error_after"].get<double>());
  EXPECT_EQ(j["max_clusters_per_draw"].get<int>(), 4);
  EXPECT_GE(j["superclusters"].get<int>(), 3);
  EXPECT_LE(j["supercluster_overdraw"].get<double>(), c["overdraw_after"].get<double>());
  const auto info = parse(run("info " + out + " --json"));
  const auto& d = info["draw"];
  EXPECT_EQ(d["supercluster"]["superclusters"], j["superclusters"]);
  EXPECT_EQ(d["supercluster"]["draws"].get<int>(), 1 + j["superclusters"].get<int>());
  EXPECT_DOUBLE_EQ(d["supercluster"]["overdraw"].get<double>(),
                   j["supercluster_overdraw"].get<double>());
  EXPECT_DOUBLE_EQ(d["multipass"]["overdraw"].get<double>(), c["overdraw_after"].get<double>());
  EXPECT_DOUBLE_EQ(d["coherence"]["overdraw_before"].get<double>(),
                   c["overdraw_before"].get<double>());
  EXPECT_NE(run("info " + out).out.find("superclusters: "), std::string::npos);
  const std::string png = (tmp_dir() / "super.png").string();
  const Result rr =
      run("render " + out + " -o " + png + " --mode supercluster --width 64 --height 48 --json -q");
  ASSERT_EQ(rr.status, 0) << rr.err;
  EXPECT_EQ(parse(rr)["draws"].get<int>(), 1 + j["superclusters"].get<int>());
  EXPECT_EQ(rr.err.find("warning"), std::string::npos) << "the stored grouping fits: " << rr.err;

  const std::string never = (tmp_dir() / "never_super.cpca").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--max-clusters-per-draw 0", "--max-clusters-per-draw: must be at least 1"},
      {"--max-clusters-per-draw 13", "is above the 12 clusters"},
      {"--max-clusters-per-draw x", "not a whole number"},
      {"--max-clusters-per-draw -2", "not a whole number"},
      {"--coherence -0.1", "--coherence: must be a finite number"},
      {"--coherence nan", "--coherence"},
      {"--coherence inf", "--coherence"}};
  for (const auto& [args, needle] : cases) {
    const Result bad = run("compress " + bake + " -o " + never + " --clusters 12 -q " + args);
    EXPECT_EQ(bad.status, 1) << args;
    EXPECT_NE(bad.err.find(needle), std::string::npos) << args << ": " << bad.err;
  }
  // A budget beyond a 64 KiB block: exit order 8, n' 16 takes 13,056 bytes per cluster.
  const std::string big =
      small_bake("cpca_order8.prtb", "--order 8 --kind exit --material phong:8");
  const Result over = run("compress " + big + " -o " + never +
                          " --clusters 8 --pca 16 --max-clusters-per-draw 6 -q");
  EXPECT_EQ(over.status, 1);
  EXPECT_NE(over.err.find("the largest that fits is 5"), std::string::npos) << over.err;
  EXPECT_FALSE(fs::exists(never));
}

TEST(CliCompress, BadInputNamesTheFile) {
  const std::string text = write_file("not_a_bake.prtb", "hello, this is not a bake\n");
  const std::string out = (tmp_dir() / "never2.cpca").string();
  Result r = run("compress " + text + " -o " + out + " -q");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("not_a_bake.prtb"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // A corrupted .cpca file: one flipped byte in the payload.
  const std::string bake = small_bake("cpca_in.prtb", "--order 3");
  const std::string good = (tmp_dir() / "good.cpca").string();
  ASSERT_EQ(run("compress " + bake + " -o " + good + " --clusters 4 --pca 1 -q").status, 0);
  std::string bytes = slurp(good);
  bytes[bytes.size() - 40] = static_cast<char>(bytes[bytes.size() - 40] ^ 0x5a);
  const std::string bad = (tmp_dir() / "flipped.cpca").string();
  std::ofstream(bad, std::ios::binary) << bytes;
  r = run("info " + bad);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("flipped.cpca"), std::string::npos) << r.err;
  // Truncated.
  const std::string cut = (tmp_dir() / "cut.cpca").string();
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 3);
  r = run("info " + cut);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("truncated"), std::string::npos) << r.err;
}

TEST(CliCompress, ExportNpy) {
  const std::string bake = small_bake("cpca_in.prtb", "--order 3");
  const std::string out = (tmp_dir() / "exp.cpca").string();
  ASSERT_EQ(run("compress " + bake + " -o " + out + " --clusters 4 --pca 2 -q").status, 0);
  const std::string dir = (tmp_dir() / "cpca_npy").string();
  const Result r = run("export " + out + " --npy " + dir + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  for (const char* name : {"positions.npy", "indices.npy", "cluster_ids.npy", "weights.npy",
                           "means.npy", "basis.npy", "pca_counts.npy", "vertex_error.npy"})
    EXPECT_TRUE(fs::exists(fs::path(dir) / name)) << name;
}

// --gltf writes one .glb (docs/file-formats.md, glTF export), which load_mesh reads back as the
// same mesh; only .cpca files export to glTF, and one of --npy and --gltf is required.
TEST(CliCompress, ExportGltf) {
  const std::string bake = small_bake("cpca_in.prtb", "--order 3");
  const std::string out = (tmp_dir() / "exp_gltf.cpca").string();
  ASSERT_EQ(run("compress " + bake + " -o " + out + " --clusters 4 --pca 2 -q").status, 0);
  const std::string glb = (tmp_dir() / "exp.glb").string();
  Result r = run("export " + out + " --gltf " + glb + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  EXPECT_EQ(j["gltf"].get<std::string>(), glb);
  EXPECT_EQ(j["bytes"].get<std::uintmax_t>(), fs::file_size(glb));
  EXPECT_EQ(slurp(glb).substr(0, 4), "glTF");
  const auto info = parse(run("mesh info " + glb + " --json"));
  const auto cpca = parse(run("info " + out + " --json"));
  EXPECT_EQ(info["vertices"], cpca["vertices"]) << info.dump();
  EXPECT_EQ(info["triangles"], cpca["triangles"]) << info.dump();
  r = run("export " + bake + " --gltf " + (tmp_dir() / "bake.glb").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("is not a .cpca compressed file"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp_dir() / "bake.glb"));
  r = run("export " + out);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("give one of --npy DIR, --npz FILE, --pifu DIR, --gltf OUT.glb"),
            std::string::npos)
      << r.err;
  r = run("export " + out + " --gltf " + (tmp_dir() / "exp.gltf").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--gltf: '"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("does not end in .glb"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp_dir() / "exp.gltf"));
  r = run("export " + out + " --gltf " + glb + " --npy " + (tmp_dir() / "both").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("excludes"), std::string::npos) << r.err;
}

TEST(CliCompress, BenchWritesTablesChartAndCsv) {
  const std::string bake = small_bake("cpca_in.prtb", "--order 3");
  const std::string dir = (tmp_dir() / "bench_compress").string();
  const Result r = run("bench compress " + bake + " --out-dir " + dir +
                       " --cluster-list 1,4 --pca-list 0,2 --clusters 4 --pca 2");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("Equal render cost"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("iterative CPCA"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(fs::path(dir) / "cpca_error_storage.png"));
  const std::string csv = slurp(fs::path(dir) / "cpca_tradeoff.csv");
  // Header, 2 main, 2 equal-cost, 4 curve points.
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 9) << csv;
}

TEST(CliBench, JsonIsOneDocumentOnStdout) {
  // Each bench command's --json: stdout parses as one JSON document as a whole (no table, no
  // JSON lines), the table and notes go to stderr.
  const std::string bake = small_bake("cpca_in.prtb", "--order 3");
  const std::string dir = (tmp_dir() / "bench_json").string();
  const std::vector<std::string> commands = {
      "bench compress " + bake + " --out-dir " + dir +
          " --cluster-list 1,4 --pca-list 0,2 --clusters 4 --pca 2 --json",
      "bench coherence " + bake + " --clusters 4 --pca 2 --bounds 0 0.05 --out-dir " + dir +
          " --json",
      "bench bake " + generated("box") + " --rays 16 --device pthread --only diffuse5 --json",
      "bench subsurface " + generated("box") +
          " --material subsurface:2,0.1,1.3 --sizes 100 400 --order 2 --rays 16 "
          "--device pthread --json"};
  for (const std::string& c : commands) {
    const Result r = run(c);
    ASSERT_EQ(r.status, 0) << c << ": " << r.err;
    nlohmann::json j;
    EXPECT_NO_THROW(j = nlohmann::json::parse(r.out)) << c << ": " << r.out;
    EXPECT_FALSE(j.is_null()) << c;
    EXPECT_EQ(r.out.find('|'), std::string::npos) << c << ": a table on stdout";
    EXPECT_NE(r.err.find('|'), std::string::npos) << c << ": the table should be on stderr";
  }
  const auto bake_doc = nlohmann::json::parse(
      run("bench bake " + generated("box") + " --rays 16 --device pthread --only diffuse5 --json")
          .out);
  ASSERT_EQ(bake_doc["configs"].size(), 1u);
  EXPECT_EQ(bake_doc["configs"][0]["name"], "diffuse5");
}

// ---- prt render / prt view / prt bench render (GL under Xvfb in CI) ----

// A small glossy file with its uncompressed transfer (made once per test binary run).
std::string small_cpca(const std::string& name, bool keep) {
  const std::string out = (tmp_dir() / name).string();
  if (!fs::exists(out)) {
    const std::string bake =
        small_bake("render_in.prtb", "--kind exit --order 3 --material phong:8");
    const Result r = run("compress " + bake + " -o " + out + " --clusters 6 --pca 2 -q" +
                         (keep ? " --keep-uncompressed" : ""));
    EXPECT_EQ(r.status, 0) << r.err;
  }
  return out;
}

TEST(CliRender, EveryModeWritesAPngAndItsFigures) {
  const std::string file = small_cpca("render_keep.cpca", true);
  for (const char* mode : {"multipass", "singlepass", "uncompressed", "unshadowed", "clusters",
                           "error", "supercluster"}) {
    const std::string png = (tmp_dir() / (std::string("r_") + mode + ".png")).string();
    fs::remove(png);
    const Result r = run("render " + file + " -o " + png + " --mode " + mode +
                         " --width 96 --height 64 --frames 2 --json -q");
    ASSERT_EQ(r.status, 0) << mode << ": " << r.err;
    const auto j = parse(r);
    EXPECT_EQ(j["width"].get<int>(), 96);
    EXPECT_EQ(j["height"].get<int>(), 64);
    EXPECT_EQ(j["mode"].get<std::string>(), mode);
    EXPECT_GT(j["frame_ms"].get<double>(), 0.0);
    EXPECT_GE(j["cpu_constants_ms"].get<double>(), 0.0);
    EXPECT_GE(j["overdraw"].get<double>(), 1.0);
    if (std::string(mode) == "multipass") {
      EXPECT_GT(j["draws"].get<int>(), 2) << "a depth pass plus one pass per cluster";
      EXPECT_GT(j["overdraw"].get<double>(), 1.0);
    } else if (std::string(mode) == "supercluster") {
      EXPECT_GE(j["draws"].get<int>(), 2) << "a depth pass plus one pass per supercluster";
      EXPECT_NE(r.err.find("stores no superclusters"), std::string::npos)
          << "the fallback for a file without superclusters says so: " << r.err;
    } else {
      EXPECT_EQ(j["draws"].get<int>(), 1);
    }
    const prt::render::Rgb8Image image = prt::render::read_png(png);
    EXPECT_EQ(image.width, 96);
    EXPECT_EQ(image.height, 64);
  }
}

TEST(CliRender, ExrIsTheLinearImageAndOtherExtensionsAreRefused) {
  const std::string file = small_cpca("render_keep.cpca", true);
  const std::string exr = (tmp_dir() / "r_linear.exr").string();
  const std::string png = (tmp_dir() / "r_linear.png").string();
  const std::string filmic = (tmp_dir() / "r_filmic.png").string();
  const std::string args = " --mode singlepass --width 48 --height 32 -q";
  ASSERT_EQ(run("render " + file + " -o " + exr + args).status, 0);
  ASSERT_EQ(run("render " + file + " -o " + png + args).status, 0);
  ASSERT_EQ(run("render " + file + " -o " + filmic + args + " --tonemap filmic").status, 0);
  const prt::Image linear = prt::load_image(exr);
  ASSERT_EQ(linear.width, 48);
  ASSERT_EQ(linear.height, 32);
  // The PNG is the EXR's values encoded (half-float storage: within 1 of 255 after encoding).
  const prt::render::Rgb8Image image = prt::render::read_png(png);
  const std::vector<std::uint8_t> encoded = prt::render::to_srgb8(linear.rgb, 0.0f);
  int worst = 0;
  for (std::size_t i = 0; i < encoded.size(); ++i)
    worst = std::max(worst, std::abs(int{encoded[i]} - int{image.rgb[i]}));
  EXPECT_LE(worst, 1);
  EXPECT_NE(prt::render::read_png(filmic).rgb, image.rgb);  // the curve changed the picture
  for (const char* bad : {"r.jpg", "r.tiff", "r"}) {
    const Result r = run("render " + file + " -o " + (tmp_dir() / bad).string() + args);
    EXPECT_NE(r.status, 0) << bad;
    EXPECT_NE(r.err.find("must end in .png or .exr"), std::string::npos) << r.err;
  }
  const Result r = run("render " + file + " -o " + exr + args + " --tonemap filmic");
  EXPECT_NE(r.err.find("--tonemap"), std::string::npos) << r.err;
}

TEST(CliRender, MultipassAndSinglepassPngsAgreeWithin1Of255) {
  const std::string file = small_cpca("render_keep.cpca", true);
  const std::string a = (tmp_dir() / "mp.png").string(), b = (tmp_dir() / "sp.png").string();
  const std::string common = " --width 128 --height 96 --camera 60,30 --light-rotation 40,10 -q";
  ASSERT_EQ(run("render " + file + " -o " + a + " --mode multipass" + common).status, 0);
  ASSERT_EQ(run("render " + file + " -o " + b + " --mode singlepass" + common).status, 0);
  const auto ia = prt::render::read_png(a), ib = prt::render::read_png(b);
  ASSERT_EQ(ia.rgb.size(), ib.rgb.size());
  int worst = 0;
  for (std::size_t i = 0; i < ia.rgb.size(); ++i)
    worst = std::max(worst, std::abs(int{ia.rgb[i]} - int{ib.rgb[i]}));
  EXPECT_LE(worst, 1);
  // The light rotation changes the picture (so the option is not ignored).
  const std::string c = (tmp_dir() / "turned.png").string();
  ASSERT_EQ(run("render " + file + " -o " + c +
                " --mode singlepass --width 128 --height 96 --camera 60,30 "
                "--light-rotation 160,10 --no-background -q")
                .status,
            0);
  const auto ic = prt::render::read_png(c);
  int changed = 0;
  for (std::size_t i = 0; i < ib.rgb.size(); ++i)
    changed = std::max(changed, std::abs(int{ib.rgb[i]} - int{ic.rgb[i]}));
  EXPECT_GT(changed, 8);
}

TEST(CliRender, BadInputIsAClearErrorAndLeavesNoImage) {
  const std::string file = small_cpca("render_keep.cpca", true);
  const std::string png = (tmp_dir() / "never.png").string();
  fs::remove(png);
  // A missing and a corrupted .cpca name the file.
  Result r = run("render " + (tmp_dir() / "missing.cpca").string() + " -o " + png);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("missing.cpca"), std::string::npos) << r.err;
  std::string bytes = slurp(file);
  bytes.resize(bytes.size() / 2);
  const std::string cut = (tmp_dir() / "half.cpca").string();
  std::ofstream(cut, std::ios::binary) << bytes;
  r = run("render " + cut + " -o " + png);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("half.cpca"), std::string::npos) << r.err;
  // An unreadable environment map names the map.
  const std::string map = write_file("not_a_map.exr", "definitely not an image");
  r = run("render " + file + " --env " + map + " -o " + png);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("not_a_map.exr"), std::string::npos) << r.err;
  // Impossible options name the option.
  for (const auto& [args, flag] : std::vector<std::pair<std::string, std::string>>{
           {"--mode wireframe", "--mode"},
           {"--camera 10", "--camera"},
           {"--camera 0,95", "--camera"},
           {"--camera 0,10,0.5", "--camera"},
           {"--camera 0,0,1e30", "--camera"},
           {"--light-rotation a,b", "--light-rotation"},
           {"--up w", "--up"},
           {"--width 0", "--width"},
           {"--frames 0", "--frames"}}) {
    r = run("render " + file + " -o " + png + " " + args);
    EXPECT_EQ(r.status, 1) << args;
    EXPECT_NE(r.err.find(flag), std::string::npos) << args << ": " << r.err;
  }
  // Uncompressed needs a file written with --keep-uncompressed.
  r = run("render " + small_cpca("render_nokeep.cpca", false) + " --mode uncompressed -o " + png);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--keep-uncompressed"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(png));
  // A failed render keeps an existing picture.
  ASSERT_EQ(run("render " + file + " -o " + png + " --width 32 --height 32 -q").status, 0);
  const std::string before = slurp(png);
  r = run("render " + file + " --env " + map + " -o " + png);
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(slurp(png), before);
}

TEST(CliRender, WithoutADisplayTheErrorSaysWhatToDo) {
  const std::string file = small_cpca("render_keep.cpca", true);
  // Run with DISPLAY removed from the environment.
  const std::string cmd = "env -u DISPLAY -u WAYLAND_DISPLAY " + std::string(PRT_EXE) + " render " +
                          file + " -o " + (tmp_dir() / "nodisplay.png").string() + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) out.append(buf.data(), n);
  const int status = pclose(pipe);
  EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 1) << out;
  EXPECT_NE(out.find("xvfb-run"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(tmp_dir() / "nodisplay.png"));
}

TEST(CliView, RunsFramesUnderXvfbAndReportsThem) {
  const std::string file = small_cpca("render_keep.cpca", true);
  for (const char* mode : {"multipass", "error"}) {
    const Result r = run("view " + file + " --frames 3 --width 200 --height 150 --mode " +
                         std::string(mode) + " --json -q");
    ASSERT_EQ(r.status, 0) << r.err;
    const auto j = parse(r);
    EXPECT_EQ(j["mode"].get<std::string>(), mode);
    EXPECT_EQ(j["frames"].get<int>(), 3);
    EXPECT_GT(j["frame_ms"].get<double>(), 0.0);
    EXPECT_EQ(j["clusters"].get<int>(), 6);
    EXPECT_EQ(j["max_pca"].get<int>(), 2);
  }
  // A screenshot of the last frame, panel included, at the window's size.
  const std::string shot = (tmp_dir() / "view_shot.png").string();
  fs::remove(shot);
  ASSERT_EQ(run("view " + file +
                " --frames 2 --width 240 --height 160 --camera 80,10,4 "
                "--light-rotation 30,0 --screenshot " +
                shot + " -q")
                .status,
            0);
  const auto image = prt::render::read_png(shot);
  EXPECT_EQ(image.width, 240);
  EXPECT_EQ(image.height, 160);
  Result r = run("view " + file + " --screenshot " + shot);
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--frames"), std::string::npos) << r.err;
  r = run("view " + file + " --frames 1 --camera 1,2,0.5");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--camera"), std::string::npos) << r.err;
  r = run("view " + small_cpca("render_nokeep.cpca", false) + " --frames 1 --mode uncompressed -q");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--keep-uncompressed"), std::string::npos) << r.err;
  r = run("view " + (tmp_dir() / "nope.cpca").string() + " --frames 1");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("nope.cpca"), std::string::npos) << r.err;
}

TEST(CliRender, BenchPrintsEveryMode) {
  const std::string file = small_cpca("render_keep.cpca", true);
  const Result r =
      run("bench render " + file + " --width 64 --height 48 --frames 2 --constants-runs 5 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  // With --json the table goes to stderr and stdout is one JSON document.
  for (const char* mode : {"multipass", "singlepass", "uncompressed", "unshadowed", "clusters",
                           "error", "supercluster", "supercluster (buffer texture)"})
    EXPECT_NE(r.err.find(std::string("| ") + mode + " |"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("CPU cluster constants alone"), std::string::npos);
  EXPECT_NE(r.err.find("supercluster vs singlepass, 8-bit sRGB: max difference"),
            std::string::npos);
  const auto j = parse(r);
  EXPECT_EQ(j["modes"].size(), 8u);
  EXPECT_LE(j["supercluster_vs_singlepass_max_8bit"].get<int>(), 1);
  EXPECT_GT(j["constants_ms_median"].get<double>(), 0.0);
}

TEST(CliReference, SplitsTheErrorAndNamesBadInput) {
  const std::string file = small_cpca("render_keep.cpca", true);
  Result r = run("reference " + file + " --vertices 12 --samples 2048 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  EXPECT_EQ(j["per_vertex"].size(), 12u);
  for (const char* k : {"total", "transfer_only", "uncompressed", "compression", "lighting"}) {
    const double e = j[k].get<double>();
    EXPECT_TRUE(std::isfinite(e) && e >= 0) << k;
  }
  // Triangle inequality: |c - r| <= |u - r| + |c - u| and |u| <= |r| (1 + unc), with each part
  // normalised by its own reference (total, uncompressed by |r|; compression by |u|).
  const double unc = j["uncompressed"].get<double>(), comp = j["compression"].get<double>();
  EXPECT_LE(j["total"].get<double>(), unc + comp * (1 + unc) + 1e-12);
  EXPECT_GT(comp, 0.0) << "6 clusters x 2 vectors cannot be lossless on this bake";
  EXPECT_GT(j["reference_rays"].get<double>(), 12.0 * 2048 - 1);
  // Without the uncompressed transfer those parts are null; bad files name the file.
  r = run("reference " + small_cpca("render_nokeep.cpca", false) +
          " --vertices 4 --samples 64 "
          "--json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(parse(r)["compression"].is_null());
  r = run("reference " + (tmp_dir() / "absent.cpca").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("absent.cpca"), std::string::npos) << r.err;
  r = run("reference " + file + " --samples 0");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--samples"), std::string::npos) << r.err;
  // More sample vertices than the mesh has (or 2^32) is refused before any allocation.
  for (const char* n : {"1000000", "4294967296"}) {
    r = run("reference " + file + " --vertices " + n);
    EXPECT_EQ(r.status, 1) << n;
    EXPECT_EQ(r.err.rfind(std::string("prt: error: --vertices: ") + n + " is more than the ", 0),
              0u)
        << r.err;
  }
}

TEST(CliBake, AutoPredictsItsErrorAndWarnsWhenTheTargetIsOutOfReach) {
  const std::string out = (tmp_dir() / "auto_warn.cpca").string();
  // A reachable target: the parts and the prediction are in the JSON, no warning.
  Result r = run("bake " + generated("plane_occluder") + " -o " + out +
                 " --auto --target-error 0.1 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  auto j = parse(r);
  const auto& a = j["auto"];
  EXPECT_TRUE(j["warnings"].empty()) << j["warnings"].dump();
  const double predicted = a["predicted_error"].get<double>();
  EXPECT_GT(predicted, 0.0);
  EXPECT_LE(predicted, 0.1);
  const double pt = a["parts"]["truncation"].get<double>(),
               ps = a["parts"]["sampling"].get<double>(),
               pc = a["parts"]["compression"].get<double>();
  EXPECT_NEAR(predicted, std::sqrt(pt * pt + ps * ps + pc * pc), 1e-9);
  EXPECT_NEAR(pc, j["compression"]["radiance_error"].get<double>(), 1e-12);
  // The result is measured against the reference after the bake, and that is the expected
  // error: the measured total with the reference's noise removed in quadrature.
  const auto& c = a["check"];
  EXPECT_EQ(c["vertices"].get<std::size_t>(), prt::pipeline::kAutoCheckVertices);
  EXPECT_EQ(c["samples"].get<std::size_t>(), prt::pipeline::kAutoCheckSamples);
  const double total = c["total"].get<double>(), noise = c["reference_noise"].get<double>();
  EXPECT_GT(noise, 0.0);
  EXPECT_NEAR(a["expected_error"].get<double>(), std::sqrt(total * total - noise * noise), 1e-9);
  EXPECT_LE(a["expected_error"].get<double>(), 0.1);
  // A .prtb is still to be compressed: its expected error adds the compression's share.
  r = run("bake " + generated("plane_occluder") + " -o " +
          (tmp_dir() / "auto_check.prtb").string() +
          " --auto --target-error 0.1 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  j = parse(r);
  const double corrected = j["auto"]["check"]["corrected"].get<double>(),
               share = j["auto"]["parts"]["compression_share"].get<double>();
  EXPECT_GT(share, 0.0);
  EXPECT_NEAR(j["auto"]["expected_error"].get<double>(),
              std::sqrt(corrected * corrected + share * share), 1e-9);
  // --no-check: no measurement, the prediction is the expected error.
  r = run("bake " + generated("plane_occluder") + " -o " + out +
          " --auto --target-error 0.1 --device pthread --json --quiet --no-check");
  ASSERT_EQ(r.status, 0) << r.err;
  j = parse(r);
  EXPECT_FALSE(j["auto"].contains("check"));
  EXPECT_EQ(j["auto"]["expected_error"], j["auto"]["predicted_error"]);
  EXPECT_EQ(run("bake " + generated("plane_occluder") + " -o " + (tmp_dir() / "nc.prtb").string() +
                " --no-check")
                .status,
            1);
  // A target beyond the caps under a map with a sun, on a small sphere (42 vertices): the bake
  // still runs, and the text and the JSON say why, with the expected error above the target;
  // --quiet hides progress, not warnings.
  const prt::Image sun = prt::test::sun_map(64, 32, 10, 8, 0.2f, 20000.0f);
  const std::string map = (tmp_dir() / "sun.hdr").string();
  prt::write_hdr(map, sun);
  const std::string ball = (tmp_dir() / "ball42.obj").string();
  prt::save_mesh(ball, prt::make_sphere(1));
  r = run("bake " + ball + " -o " + out + " --env " + map +
          " --auto --target-error 1e-4 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  j = parse(r);
  ASSERT_FALSE(j["warnings"].empty());
  EXPECT_GT(j["auto"]["expected_error"].get<double>(), 1e-4);
  EXPECT_NE(r.err.find("warning: --target-error"), std::string::npos) << r.err;
}

TEST(CliReference, ReportsItsNoiseUnderASunAndWarnsWhenItHidesAPart) {
  // A 64 x 32 map: a dim sky and one texel 10^4 brighter (exact in half precision).
  const prt::Image img = prt::test::sun_map(64, 32, 4, 8, 0.5f, 5000.0f);
  const std::string map = (tmp_dir() / "sun.exr").string();
  prt::write_exr(map, img);
  const std::string file = small_cpca("render_keep.cpca", true);
  const std::string args = "reference " + file + " --env " + map + " --vertices 8 --json";
  Result r = run(args + " --samples 1024");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto on = parse(r);
  EXPECT_TRUE(on["env_sampling"].get<bool>());
  EXPECT_TRUE(on["warnings"].is_array());
  for (const char* k : {"total", "transfer_only", "uncompressed", "lighting"})
    EXPECT_GE(on["reference_noise"][k].get<double>(), 0.0) << k;
  EXPECT_EQ(on["reference_noise"]["total"].get<double>(),
            on["reference_relative_std_error"].get<double>());
  // BRDF sampling alone: the same vertices, far noisier.
  r = run(args + " --samples 1024 --no-env-sampling");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto off = parse(r);
  EXPECT_FALSE(off["env_sampling"].get<bool>());
  EXPECT_GT(off["reference_relative_std_error"].get<double>(),
            2.0 * on["reference_relative_std_error"].get<double>());
  // Another reference seed: the same vertices, an independent reference.
  r = run(args + " --samples 1024 --reference-seed 99");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto other = parse(r);
  EXPECT_EQ(other["reference_seed"].get<std::uint64_t>(), 99u);
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(other["per_vertex"][i]["vertex"], on["per_vertex"][i]["vertex"]);
    EXPECT_NE(other["per_vertex"][i]["reference"], on["per_vertex"][i]["reference"]);
  }
  // Four paths per vertex under the built-in sky: a relative noise of ~0.3 hides the parts of
  // a few percent (lighting and uncompressed measure ~0.02 and ~0.05 at 4096 paths); warned
  // on stderr and in the JSON.
  r = run("reference " + file + " --vertices 8 --samples 4 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_FALSE(parse(r)["warnings"].empty());
  EXPECT_NE(r.err.find("warning: "), std::string::npos) << r.err;
}

TEST(CliBake, AutoModelsOnlyWhatTheSceneNeeds) {
  const std::string out = (tmp_dir() / "auto.prtb").string();
  auto choice = [](const nlohmann::json& j, const std::string& option) {
    for (const auto& c : j["auto"]["choices"])
      if (c["option"] == option) {
        EXPECT_FALSE(c["reason"].get<std::string>().empty()) << option;
        return c["value"].get<std::string>();
      }
    ADD_FAILURE() << "no choice for " << option;
    return std::string();
  };
  // A convex sphere: no shadow rays, no bounces, vectors for Lambert.
  Result r = run("bake " + generated("sphere") + " -o " + out +
                 " --auto --target-error 0.05 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  auto j = parse(r);
  EXPECT_EQ(choice(j, "--kind"), "diffuse");
  EXPECT_EQ(choice(j, "--shadows"), "off");
  EXPECT_EQ(choice(j, "--bounces"), "0");
  EXPECT_EQ(j["rays"].get<std::uint64_t>(), j["auto"]["pilot_rays"].get<std::uint64_t>())
      << "a convex mesh casts only the pilot's rays";
  // The plane under its occluder shadows itself; a tighter target never asks for fewer rays.
  r = run("bake " + generated("plane_occluder") + " -o " + out +
          " --auto --target-error 0.05 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  j = parse(r);
  EXPECT_EQ(choice(j, "--shadows"), "on");
  const auto loose = j["rays"].get<std::uint64_t>();
  EXPECT_GT(loose, j["auto"]["pilot_rays"].get<std::uint64_t>());
  r = run("bake " + generated("plane_occluder") + " -o " + out +
          " --auto --target-error 0.005 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_GT(parse(r)["rays"].get<std::uint64_t>(), loose);
  // A glossy material gets matrices with an exit order from its lobe.
  r = run("bake " + generated("sphere") + " -o " + out +
          " --auto --material phong:8 --target-error 0.05 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  j = parse(r);
  EXPECT_EQ(choice(j, "--kind"), "exit");
  EXPECT_GE(std::stoi(choice(j, "--exit-order")), 2);
  // Impossible combinations name the option.
  for (const auto& [args, flag] : std::vector<std::pair<std::string, std::string>>{
           {"--auto --rays 64", "--auto"},
           {"--auto --order 3", "--auto"},
           {"--target-error 0.1", "--target-error"},
           {"--auto --target-error 2", "--target-error"},
           {"--uniform-rays", "--uniform-rays"},
           {"--accumulate half", "--accumulate"},
           {"--auto --keep-uncompressed", "--keep-uncompressed"}}) {
    r = run("bake " + generated("sphere") + " -o " + out + " " + args + " --quiet");
    EXPECT_EQ(r.status, 1) << args;
    EXPECT_NE(r.err.find(flag), std::string::npos) << args << ": " << r.err;
  }
}

TEST(CliBake, AutoRaysPerVertexAndCompressionCountEveryRay) {
  const std::string cpca = (tmp_dir() / "auto.cpca").string();
  auto choice = [](const nlohmann::json& j, const std::string& option) {
    for (const auto& c : j["auto"]["choices"])
      if (c["option"] == option) return c["value"].get<std::string>();
    ADD_FAILURE() << "no choice for " << option;
    return std::string();
  };
  Result r = run("bake " + generated("plane_occluder") + " -o " + cpca +
                 " --auto --target-error 0.02 --keep-uncompressed --device pthread --json "
                 "--quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  EXPECT_EQ(choice(j, "--rays").rfind("per vertex", 0), 0u) << choice(j, "--rays");
  ASSERT_GT(j["ray_levels"].size(), 1u);
  // Every ray: the pilot's, then each vertex's count once per pass (direct and bounces).
  const int passes = 1 + std::stoi(choice(j, "--bounces"));
  std::uint64_t bake_rays = 0, vertices = 0;
  for (const auto& l : j["ray_levels"]) {
    bake_rays += l["rays"].get<std::uint64_t>() * l["vertices"].get<std::uint64_t>();
    vertices += l["vertices"].get<std::uint64_t>();
  }
  EXPECT_EQ(vertices, j["vertices"].get<std::uint64_t>());
  EXPECT_EQ(j["rays"].get<std::uint64_t>(),
            j["auto"]["pilot_rays"].get<std::uint64_t>() + passes * bake_rays);
  // The compression: chosen clusters and vectors, meeting (E/2)^2, written as a .cpca that the
  // other commands read.
  EXPECT_FALSE(choice(j, "--clusters").empty());
  EXPECT_LE(j["compression"]["relative_error"].get<double>(),
            j["compression"]["target"].get<double>() * (1 + 1e-6));
  EXPECT_DOUBLE_EQ(j["compression"]["target"].get<double>(), 0.01 * 0.01);
  r = run("info " + cpca + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(parse(r)["clusters"].get<std::uint64_t>(), std::stoull(choice(j, "--clusters")));
  // --uniform-rays: one level.
  r = run("bake " + generated("plane_occluder") + " -o " + (tmp_dir() / "u.prtb").string() +
          " --auto --uniform-rays --target-error 0.02 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(parse(r)["ray_levels"].size(), 1u);
  // A .cpca output needs --auto.
  r = run("bake " + generated("plane_occluder") + " -o " + cpca + ".x.cpca --quiet");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find(".cpca output needs --auto"), std::string::npos) << r.err;
}

TEST(CliBake, DoubleAccumulationIsCloseToFloat) {
  const std::string a = (tmp_dir() / "acc_f.prtb").string();
  const std::string b = (tmp_dir() / "acc_d.prtb").string();
  for (const auto& [out, acc] : {std::pair{a, "float"}, std::pair{b, "double"}}) {
    Result r = run("bake " + generated("plane_occluder") + " -o " + out +
                   " --rays 2048 --order 3 --device pthread --json --quiet --accumulate " + acc);
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_EQ(parse(r)["accumulate"], acc);
  }
  const prt::BakeFile fa = prt::read_bake(a), fb = prt::read_bake(b);
  ASSERT_EQ(fa.transfer.size(), fb.transfer.size());
  double worst = 0, differ = 0;
  for (std::size_t i = 0; i < fa.transfer.size(); ++i) {
    worst = std::max(worst, std::abs(double(fa.transfer[i]) - fb.transfer[i]));
    differ += fa.transfer[i] != fb.transfer[i];
  }
  // 2048 rays, two blocks: float sums stay within ~(1024 + 2) u of the exact sum.
  EXPECT_LT(worst, 1e-4);
  EXPECT_GT(differ, 0) << "double accumulation changed no bit";
}

TEST(CliBake, VertexRaysFileSetsEachVertexsCount) {
  const std::string out = (tmp_dir() / "vr.prtb").string();
  Result r = run("bake " + generated("sphere") + " -o " + out +
                 " --rays 16 --order 2 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  const std::size_t vertices = parse(r)["vertices"].get<std::size_t>();
  const std::string counts = (tmp_dir() / "vr.txt").string();
  std::uint64_t expected = 0;
  {
    std::ofstream f(counts);
    for (std::size_t v = 0; v < vertices; ++v) {
      const int c = v % 3 == 0 ? 128 : 32;
      expected += static_cast<std::uint64_t>(c);
      f << c << (v % 10 == 9 ? "\n" : " ");
    }
  }
  r = run("bake " + generated("sphere") + " -o " + out + " --vertex-rays " + counts +
          " --order 2 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  EXPECT_EQ(j["rays"].get<std::uint64_t>(), expected);
  ASSERT_EQ(j["ray_levels"].size(), 2u);
  EXPECT_EQ(j["ray_levels"][0]["rays"], 32);
  EXPECT_EQ(j["ray_levels"][1]["rays"], 128);
  EXPECT_EQ(j["rays_per_vertex"]["max"], 128);
  // Bad files name the file and the problem; --rays or --auto with it name --vertex-rays.
  const std::string short_file = (tmp_dir() / "vr_short.txt").string();
  const std::string bad_file = (tmp_dir() / "vr_bad.txt").string();
  std::ofstream(short_file) << "64 64 64\n";
  std::ofstream(bad_file) << "64 sixty-four 64\n";
  for (const auto& [args, needle] : std::vector<std::pair<std::string, std::string>>{
           {"--vertex-rays " + short_file, "3 ray counts for a mesh of"},
           {"--vertex-rays " + bad_file, "entry 1 ('sixty-four')"},
           {"--vertex-rays " + counts + " --rays 64", "--vertex-rays: replaces --rays"},
           {"--vertex-rays " + counts + " --auto", "--vertex-rays: --auto chooses"},
           {"--vertex-rays " + (tmp_dir() / "none.txt").string(), "cannot open"}}) {
    r = run("bake " + generated("sphere") + " -o " + out + " " + args + " --quiet");
    EXPECT_EQ(r.status, 1) << args;
    EXPECT_NE(r.err.find(needle), std::string::npos) << args << ": " << r.err;
  }
}

// ---- The up axis (recorded at bake time) and the lighting window ----

// A copy of the OBJ at `path` turned by up_rotation('y') of host/lighting/environment.h, (x, y, z) ->
// (x, z, -y): its +z becomes +y, so a z-up scene becomes the same scene standing on +y.
std::string y_up_copy(const std::string& path, const std::string& name) {
  const std::string out = (tmp_dir() / name).string();
  std::ifstream in(path);
  std::ofstream o(out);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string tag;
    double x = 0, y = 0, z = 0;
    if ((ls >> tag) && (tag == "v" || tag == "vn") && (ls >> x >> y >> z)) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "%s %.9g %.9g %.9g", tag.c_str(), x, z, -y);
      o << buf << "\n";
    } else {
      o << line << "\n";
    }
  }
  return out;
}

// The plane under its occluder, z-up, and the same scene y-up baked with --up y, both
// compressed with their uncompressed transfer (made once per test binary run).
struct UpFiles {
  std::string z_cpca, y_cpca, y_prtb;
};
const UpFiles& up_files() {
  static const UpFiles files = [] {
    UpFiles f;
    // Per process: ctest runs the tests that share these files in parallel processes.
    const std::string id = std::to_string(getpid());
    const std::string z_mesh = generated("plane_occluder");
    const std::string y_mesh = y_up_copy(z_mesh, "plane_occluder_y_up_" + id + ".obj");
    const std::string z_prtb = (tmp_dir() / ("up_z_" + id + ".prtb")).string();
    f.y_prtb = (tmp_dir() / ("up_y_" + id + ".prtb")).string();
    f.z_cpca = (tmp_dir() / ("up_z_" + id + ".cpca")).string();
    f.y_cpca = (tmp_dir() / ("up_y_" + id + ".cpca")).string();
    const std::string bake = " --order 3 --rays 64 --device pthread --quiet";
    EXPECT_EQ(run("bake " + z_mesh + " -o " + z_prtb + bake).status, 0);
    EXPECT_EQ(run("bake " + y_mesh + " -o " + f.y_prtb + " --up y" + bake).status, 0);
    for (const auto& [in, out] : {std::pair{z_prtb, f.z_cpca}, std::pair{f.y_prtb, f.y_cpca}})
      EXPECT_EQ(run("compress " + in + " -o " + out +
                    " --clusters 8 --pca 2 -q "
                    "--keep-uncompressed")
                    .status,
                0);
    return f;
  }();
  return files;
}

// sqrt(sum |a - b|^2 / sum |b|^2) over the per-vertex RGB triples under `key` of two
// `prt reference --json` results.
double relative_difference(const nlohmann::json& a, const nlohmann::json& b,
                           const std::string& key) {
  double diff = 0, norm = 0;
  EXPECT_EQ(a["per_vertex"].size(), b["per_vertex"].size());
  for (std::size_t i = 0; i < a["per_vertex"].size(); ++i)
    for (int c = 0; c < 3; ++c) {
      const double x = a["per_vertex"][i][key][c].get<double>();
      const double y = b["per_vertex"][i][key][c].get<double>();
      diff += (x - y) * (x - y);
      norm += y * y;
    }
  return std::sqrt(diff / norm);
}

TEST(CliUp, BakeRecordsTheAxisCompressKeepsItBadAxesAreRefused) {
  const UpFiles& f = up_files();
  EXPECT_EQ(parse(run("info " + f.y_prtb + " --json"))["up"], "y");
  EXPECT_EQ(parse(run("info " + f.y_cpca + " --json"))["up"], "y");
  EXPECT_EQ(parse(run("info " + f.z_cpca + " --json"))["up"], "z");
  const Result r = run("bake " + generated("sphere") + " -o " + (tmp_dir() / "up_x.prtb").string() +
                       " --up x --order 2 --rays 8 --device pthread --json --quiet");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(parse(r)["up"], "x");
  for (const char* bad : {"w", "Y", "xy", "''"}) {
    const Result b = run("bake " + generated("sphere") + " -o " +
                         (tmp_dir() / "up_bad.prtb").string() + " --up " + bad + " --quiet");
    EXPECT_EQ(b.status, 1) << bad;
    EXPECT_NE(b.err.find("--up"), std::string::npos) << bad << ": " << b.err;
  }
  EXPECT_FALSE(fs::exists(tmp_dir() / "up_bad.prtb"));
}

// The same scene z-up (baked with --up z) and y-up (baked with --up y) is measured under the
// same physical lighting: the reference radiance agrees to its noise and the PRT error stays
// small. Measuring the y-up file under the z-up lighting (--up z) is another lighting: the
// radiance differs far beyond the noise. Without the file's axis the reference would measure
// every file z-up.
TEST(CliUp, ReferenceMeasuresUnderTheFilesAxis) {
  const UpFiles& f = up_files();
  const std::string opts = " --vertices 16 --samples 4096 --json";
  Result r = run("reference " + f.z_cpca + opts);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto z = parse(r);
  r = run("reference " + f.y_cpca + opts);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto y = parse(r);
  EXPECT_EQ(z["up"], "z");
  EXPECT_EQ(y["up"], "y");
  const double noise = std::hypot(z["reference_relative_std_error"].get<double>(),
                                  y["reference_relative_std_error"].get<double>());
  ASSERT_GT(noise, 0.0);
  EXPECT_LT(relative_difference(y, z, "reference"), 4 * noise);
  for (const auto* j : {&z, &y}) EXPECT_LT((*j)["total"].get<double>(), 0.05) << j->dump();
  r = run("reference " + f.y_cpca + opts + " --up z");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto wrong = parse(r);
  EXPECT_EQ(wrong["up"], "z");
  EXPECT_NE(r.err.find("warning: --up z overrides the up axis y recorded in"), std::string::npos)
      << r.err;
  EXPECT_GT(relative_difference(wrong, z, "reference"), 20 * noise);
}

TEST(CliUp, RenderViewAndBenchTakeTheFilesAxisByDefault) {
  const UpFiles& f = up_files();
  const auto png = [](const char* name) { return (tmp_dir() / name).string(); };
  const std::string size = " --width 64 --height 48 -q";
  Result r = run("render " + f.y_cpca + " -o " + png("up_default.png") + size + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(parse(r)["up"], "y");
  ASSERT_EQ(run("render " + f.y_cpca + " -o " + png("up_y.png") + size + " --up y").status, 0);
  r = run("render " + f.y_cpca + " -o " + png("up_z.png") + " --width 64 --height 48 --up z");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("warning: --up z overrides the up axis y recorded in"), std::string::npos)
      << r.err;
  EXPECT_EQ(slurp(png("up_default.png")), slurp(png("up_y.png")));
  EXPECT_NE(slurp(png("up_default.png")), slurp(png("up_z.png")));
  r = run("bench render " + f.y_cpca +
          " --width 32 --height 24 --frames 1 --constants-runs 1 "
          "--json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out.substr(r.out.find('{')))["up"], "y");
  r = run("view " + f.y_cpca + " --frames 1 --width 64 --height 48 --json -q");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(parse(r)["up"], "y");
}

TEST(CliWindow, RenderWindowsTheLightingAndBadNamesAreRefused) {
  const UpFiles& f = up_files();
  const auto png = [](const char* name) {
    return (tmp_dir() / (std::string(name) + ".png")).string();
  };
  const std::string size = " --width 64 --height 48 -q";
  for (const char* w : {"none", "hanning", "lanczos"}) {
    const Result r = run("render " + f.y_cpca + " -o " + png(w) + size + " --json --window " + w);
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_EQ(parse(r)["window"], w);
  }
  EXPECT_NE(slurp(png("none")), slurp(png("hanning")));
  EXPECT_NE(slurp(png("hanning")), slurp(png("lanczos")));
  for (const std::string& cmd :
       {"render " + f.y_cpca + " -o " + png("box.png"), "bench render " + f.y_cpca,
        "view " + f.y_cpca + " --frames 1", "reference " + f.y_cpca,
        "bake " + generated("sphere") + " --auto -o " + png("box.prtb")}) {
    const Result r = run(cmd + " --window box");
    EXPECT_EQ(r.status, 1) << cmd;
    EXPECT_NE(r.err.find("--window: unknown window 'box' (one of none, hanning, lanczos)"),
              std::string::npos)
        << cmd << ": " << r.err;
  }
  EXPECT_FALSE(fs::exists(png("box.png")));
  // Without --auto a bake has no lighting to window.
  const Result r =
      run("bake " + generated("sphere") + " -o " + png("box.prtb") + " --window hanning --quiet");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--window: needs --auto"), std::string::npos) << r.err;
}

// The window applies to the PRT side only: the reference radiance is the same (same seed, full
// map), the PRT radiance differs, and the lighting part of the error grows (order 3 Hanning
// keeps 3/4 of band 1 and 1/4 of band 2).
TEST(CliWindow, ReferenceChargesTheWindowToThePrtSide) {
  const UpFiles& f = up_files();
  const std::string opts = " --vertices 12 --samples 2048 --json";
  Result r = run("reference " + f.y_cpca + opts);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto none = parse(r);
  r = run("reference " + f.y_cpca + opts + " --window hanning");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto hanning = parse(r);
  EXPECT_EQ(none["window"], "none");
  EXPECT_EQ(hanning["window"], "hanning");
  EXPECT_EQ(relative_difference(hanning, none, "reference"), 0.0);
  EXPECT_GT(relative_difference(hanning, none, "cpca"), 0.01);
  EXPECT_GT(hanning["lighting"].get<double>(), 2 * none["lighting"].get<double>());
  EXPECT_NE(hanning["total"].get<double>(), none["total"].get<double>());
}

// --auto with a window: the light order is planned with the window's cost, and says so.
TEST(CliWindow, AutoPlansTheLightOrderWithTheWindow) {
  const std::string out = (tmp_dir() / "auto_window.prtb").string();
  auto order = [&](const std::string& window, std::string* reason) {
    const Result r =
        run("bake " + generated("sphere") + " -o " + out +
            " --auto --target-error 0.05 --device pthread --json --quiet" + " --window " + window);
    EXPECT_EQ(r.status, 0) << r.err;
    const auto j = parse(r);
    EXPECT_EQ(j["auto"]["window"], window);
    for (const auto& c : j["auto"]["choices"])
      if (c["option"] == "--order") {
        *reason = c["reason"].get<std::string>();
        return std::stoi(c["value"].get<std::string>());
      }
    ADD_FAILURE() << "no --order choice";
    return 0;
  };
  std::string none_reason, hanning_reason;
  const int none = order("none", &none_reason);
  const int hanning = order("hanning", &hanning_reason);
  // Hanning attenuates every band above 0, so it needs more bands to lose no more than E/2.
  EXPECT_GT(hanning, none);
  EXPECT_NE(hanning_reason.find("hanning window"), std::string::npos) << hanning_reason;
  EXPECT_EQ(none_reason.find("window"), std::string::npos) << none_reason;
}

TEST(CliBench, TradeoffWindowSweepAndUpAxisUnderSeveralEnvironments) {
  // The built-in sky (nothing above band 4) and a map with a sun (energy in every band).
  const prt::Image img = prt::test::sun_map(64, 32, 20, 6, 0.5f, 2000.0f);
  const std::string map = (tmp_dir() / "tradeoff_sun.exr").string();
  prt::write_exr(map, img);
  const std::string dir = (tmp_dir() / "tradeoff_window").string();
  const Result r = run("bench tradeoff " + generated("plane_occluder") +
                       " --quick --subdivide-to 0 --vertices 8 --reference-samples 256 "
                       "--device pthread --sweeps window --up y --env sky," +
                       map + " --out-dir " + dir + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = parse(r);
  ASSERT_EQ(j["environments"], nlohmann::json::parse(R"(["sky", "tradeoff_sun"])"));
  ASSERT_EQ(j["points"].size(), 6u) << j.dump(2);
  std::map<std::string, nlohmann::json> point;
  for (const auto& p : j["points"]) {
    EXPECT_EQ(p["sweep"], "window");
    point[p["setting"].get<std::string>()] = p;
  }
  auto part = [&](const std::string& setting, const char* env, const char* key) {
    return point.at(setting)["environments"][env][key].get<double>();
  };
  for (const char* bake : {"diffuse order=5", "glossy order=3"}) {
    const std::string b = bake;
    ASSERT_EQ(point.count(b + " none") + point.count(b + " hanning") + point.count(b + " lanczos"),
              3u)
        << b;
    // The first environment's error is the point's own.
    EXPECT_EQ(point[b + " none"]["relative_error"].get<double>(),
              part(b + " none", "sky", "relative_error"));
    for (const char* env : {"sky", "tradeoff_sun"}) {
      EXPECT_NE(part(b + " none", env, "relative_error"),
                part(b + " hanning", env, "relative_error"))
          << b << " " << env;
      EXPECT_NE(part(b + " none", env, "relative_error"),
                part(b + " lanczos", env, "relative_error"))
          << b << " " << env;
      // The window changes the SH lighting, not the transfer's sampling: only the lighting
      // part moves by much.
      EXPECT_NE(part(b + " none", env, "lighting"), part(b + " hanning", env, "lighting"));
      EXPECT_TRUE(point[b + " none"]["environments"][env]["compression"].is_null());
    }
    // The sun's bands above the order are lost; the sky has almost none there.
    EXPECT_GT(part(b + " none", "tradeoff_sun", "lighting"),
              3.0 * part(b + " none", "sky", "lighting"))
        << b;
    EXPECT_NE(part(b + " none", "tradeoff_sun", "relative_error"),
              part(b + " none", "sky", "relative_error"))
        << b;
  }
  const std::string md = slurp(fs::path(dir) / "tradeoff.md");
  for (const char* s : {"| bake | environment | error, none | error, hanning | error, lanczos |",
                        " error, sky | error, tradeoff_sun |", "(up y)",
                        "The error's parts under sky", "The error's parts under tradeoff_sun"})
    EXPECT_NE(md.find(s), std::string::npos) << s << "\n" << md;
  // The CSV: one row per point and environment.
  const std::string csv = slurp(fs::path(dir) / "tradeoff.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 12) << csv;
  EXPECT_NE(csv.find("window,diffuse order=5 none,tradeoff_sun,"), std::string::npos) << csv;
  const Result bad = run("bench tradeoff " + generated("plane_occluder") +
                         " --subdivide-to 0 --sweeps windows --quick");
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.err.find("--sweeps"), std::string::npos) << bad.err;
}

}  // namespace

// prt sh check: the numerical health of the SH core, the figures the README quotes, and with
// --stability the table of docs/stability.md (SH at 31 bands, 1000 composed rotations, the
// least-squares projection against the Gram matrix's condition number, extreme materials).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "host/core/brdf.h"
#include "host/cli/commands.h"
#include "host/core/error.h"
#include "host/core/sh.h"
#include "host/core/sh_check.h"

namespace prt::cli {
namespace {

// The extremes of the materials: Phong 1 to 10,000, Ward from 1 down to kMinWardAlpha (isotropic and
// anisotropic), Lambert; each at albedo 0 and 1.
const char* const kExtremeMaterials[] = {"lambert",    "phong:1",     "phong:10",       "phong:100",
                                         "phong:1000", "phong:10000", "ward:1",         "ward:0.1",
                                         "ward:0.01",  "ward:0.001",  "ward:0.001,0.01"};

// The stability table (docs/stability.md). `order31` is the SH order of the first section,
// `material_order` the exit and light order of the material section.
void print_stability(int order31, int material_order, unsigned seed, bool json) {
  nlohmann::json out;
  // SH at 31 bands.
  const auto ortho = sh::orthonormality_error(order31);
  const double rot = sh::rotation_error(order31, seed);
  const double block = sh::rotation_orthogonality_error(order31, seed);
  out["sh"] = {{"order", order31},
               {"orthonormality_error", ortho.max_abs_error},
               {"rotation_error", rot},
               {"block_orthogonality_error", block}};
  if (!json) {
    std::printf("SH at order %d (bands 0..%d)\n", order31, order31 - 1);
    std::printf("  orthonormality, exact quadrature, max |G - I|      %.3e\n", ortho.max_abs_error);
    std::printf("  rotation, |f(R^T s) from Rot(R) c - f(s)| max      %.3e\n", rot);
    std::printf("  band-block orthogonality, max |B B^T - I|          %.3e\n", block);
  }

  // 1000 composed rotations.
  constexpr int kComposedOrder = 10, kComposedCount = 1000;
  const auto comp = sh::composed_rotations(kComposedOrder, kComposedCount, seed);
  out["composed_rotations"] = {{"order", comp.order},
                               {"count", comp.count},
                               {"norm_drift", comp.norm_drift},
                               {"sequence_vs_single", comp.sequence_vs_single},
                               {"product_orthogonality", comp.product_orthogonality},
                               {"product_rounding", comp.product_rounding}};
  if (!json) {
    std::printf("\n%d composed random rotations, order %d\n", comp.count, comp.order);
    std::printf("  norm drift | |v_1000| / |v_0| - 1 |                %.3e\n", comp.norm_drift);
    std::printf("  one by one vs product, max |diff| / |v_0|           %.3e\n",
                comp.sequence_vs_single);
    std::printf("  double product of the 3x3s, max |M^T M - I|        %.3e\n",
                comp.product_orthogonality);
    std::printf("  double product vs long double, max |M - M_ld|      %.3e\n",
                comp.product_rounding);
  }

  // The least-squares projection against the Gram matrix's condition number.
  nlohmann::json gram = nlohmann::json::array();
  if (!json) {
    std::printf(
        "\nLeast-squares hemispherical projection, floor %.0e (host/core/brdf.h); bounds with "
        "the floor: |P| <= %.0e, |P|_H <= %.0e\n",
        kGramEigenFloor, 1.0 / kGramEigenFloor, 1.0 / std::sqrt(kGramEigenFloor));
    std::printf("  %5s %10s %10s %7s | %-21s | %-21s | %-21s\n", "order", "cond(A)", "min eig",
                "floored", "|P|: floor, none", "|P|_H: floor, none", "round trip: floor, none");
  }
  for (int order = 2; order <= 10; ++order) {
    const auto w = least_squares_stability(order, kGramEigenFloor);
    const auto n = least_squares_stability(order, 0.0);
    gram.push_back(
        {{"order", order},
         {"condition_number", w.condition_number},
         {"min_eigenvalue", w.min_eigenvalue},
         {"floored", w.floored},
         {"amplification", {w.amplification, n.amplification}},
         {"hemisphere_amplification", {w.hemisphere_amplification, n.hemisphere_amplification}},
         {"round_trip_error", {w.round_trip_error, n.round_trip_error}}});
    if (!json) {
      std::printf("  %5d %10.3e %10.3e %7d | %9.3e %9.3e   | %9.3e %9.3e   | %9.3e %9.3e\n", order,
                  w.condition_number, w.min_eigenvalue, w.floored, w.amplification, n.amplification,
                  w.hemisphere_amplification, n.hemisphere_amplification, w.round_trip_error,
                  n.round_trip_error);
    }
  }
  out["least_squares"] = gram;

  // Extreme materials.
  nlohmann::json mats = nlohmann::json::array();
  std::vector<std::string> warnings;
  if (!json) {
    std::printf(
        "\nExtreme materials, exit and light order %d, least squares (warn above %.0f%% "
        "of the lobe's energy in bands >= %d)\n",
        material_order, 100.0 * kLobeWarnEnergyFraction, material_order);
    std::printf("  %-16s %10s %12s %10s %10s %8s %6s\n", "material", "lobe (rad)", "energy lost",
                "max|B|", "max|C|", "finite", "warns");
  }
  for (const char* spec : kExtremeMaterials) {
    const Material m1 = parse_material(spec, Eigen::Vector3f(1, 1, 1));
    const Material m0 = parse_material(spec, Eigen::Vector3f(0, 0, 0));
    const Eigen::MatrixXd B = brdf_operator(m1, material_order, material_order);
    const Eigen::MatrixXd C =
        local_operator(m1, material_order, material_order, Projection::LeastSquares);
    // Albedo 0 and 1 must give the same (unit-albedo) operators; the bake scales them.
    const bool albedo_free =
        (brdf_operator(m0, material_order, material_order).array() == B.array()).all() &&
        (local_operator(m0, material_order, material_order, Projection::LeastSquares).array() ==
         C.array())
            .all();
    const bool finite = B.allFinite() && C.allFinite() && albedo_free;
    const std::string warning = lobe_resolution_warning(m1, material_order, material_order);
    const double lost = lobe_energy_above(m1, material_order);
    mats.push_back({{"material", spec},
                    {"lobe_width", lobe_width(m1)},
                    {"energy_above", lost},
                    {"max_abs_B", B.cwiseAbs().maxCoeff()},
                    {"max_abs_C", C.cwiseAbs().maxCoeff()},
                    {"finite", finite},
                    {"warning", warning}});
    if (!warning.empty()) warnings.push_back(warning);
    if (!json) {
      std::printf("  %-16s %10.3g %11.3g%% %10.3e %10.3e %8s %6s\n", spec, lobe_width(m1),
                  100.0 * lost, B.cwiseAbs().maxCoeff(), C.cwiseAbs().maxCoeff(),
                  finite ? "yes" : "NO", warning.empty() ? "no" : "yes");
    }
  }
  out["materials"] = mats;
  if (json) {
    print_json(out);
    return;
  }
  std::printf(
      "  (finite: B and C have no NaN or inf, and albedo 0 and 1 give the same operators)\n");
  for (const std::string& w : warnings) std::printf("  warning: %s\n", w.c_str());
}

}  // namespace

void register_sh(CLI::App& app) {
  auto* sh = app.add_subcommand("sh", "Spherical-harmonics diagnostics");
  sh->require_subcommand(1);
  auto* check = sh->add_subcommand(
      "check", "Orthonormality and rotation error per order, hemisphere Gram condition numbers");
  struct Opts {
    std::vector<int> orders{1, 2, 5, 10, 20, 31};
    int gram_max = 10;
    unsigned seed = 1;
    bool json = false;
    bool stability = false;
    int stability_order = 31;
    int material_order = 5;
  };
  auto o = std::make_shared<Opts>();
  check->add_option("--orders", o->orders, "Orders (number of bands) to check")
      ->check(CLI::Range(1, sh::kMaxOrder))
      ->capture_default_str();
  check->add_option("--gram-max-order", o->gram_max, "Largest order of the Gram condition table")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  check->add_option("--seed", o->seed, "Seed of the random rotations and coefficients")
      ->capture_default_str();
  check->add_flag("--json", o->json, "Print JSON");
  check->add_flag("--stability", o->stability,
                  "Print the stability table of docs/stability.md instead (SH at 31 bands, "
                  "1000 composed rotations, least squares against the Gram condition number, "
                  "extreme materials)");
  check
      ->add_option("--stability-order", o->stability_order,
                   "SH order of the stability table's first section")
      ->check(CLI::Range(1, sh::kMaxOrder))
      ->capture_default_str();
  check
      ->add_option("--material-order", o->material_order,
                   "Exit and light order of the stability table's material section")
      ->check(CLI::Range(1, kMaxOperatorOrder))
      ->capture_default_str();
  check->callback([o] {
    if (o->stability) {
      print_stability(o->stability_order, o->material_order, o->seed, o->json);
      return;
    }
    nlohmann::json rows = nlohmann::json::array();
    if (!o->json)
      std::printf("%6s %22s %22s %10s\n", "order", "orthonormality max|G-I|", "rotation max error",
                  "seconds");
    for (int n : o->orders) {
      auto t0 = std::chrono::steady_clock::now();
      const auto ortho = sh::orthonormality_error(n);
      const double rot = sh::rotation_error(n, o->seed);
      const double secs =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      rows.push_back({{"order", n},
                      {"orthonormality_error", ortho.max_abs_error},
                      {"rotation_error", rot},
                      {"seconds", secs}});
      if (!o->json) std::printf("%6d %22.3e %22.3e %10.3f\n", n, ortho.max_abs_error, rot, secs);
    }
    const auto cond = sh::gram_condition_numbers(o->gram_max);
    nlohmann::json gram = nlohmann::json::array();
    if (!o->json) std::printf("\n%6s %22s\n", "order", "cond(hemisphere Gram)");
    for (std::size_t i = 0; i < cond.size(); ++i) {
      gram.push_back({{"order", i + 1}, {"condition_number", cond[i]}});
      if (!o->json) std::printf("%6zu %22.6g\n", i + 1, cond[i]);
    }
    if (o->json) print_json({{"orders", rows}, {"hemisphere_gram", gram}});
  });
}

}  // namespace prt::cli

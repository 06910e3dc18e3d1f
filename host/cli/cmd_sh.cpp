// prt sh check: the numerical health of the SH core, the figures the README quotes.
#include <chrono>
#include <cstdio>

#include "host/cli/commands.h"
#include "host/error.h"
#include "host/sh.h"
#include "host/sh_check.h"

namespace prt::cli {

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
  check->callback([o] {
    nlohmann::json rows = nlohmann::json::array();
    if (!o->json) std::printf("%6s %22s %22s %10s\n", "order", "orthonormality max|G-I|",
                              "rotation max error", "seconds");
    for (int n : o->orders) {
      auto t0 = std::chrono::steady_clock::now();
      const auto ortho = sh::orthonormality_error(n);
      const double rot = sh::rotation_error(n, o->seed);
      const double secs =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      rows.push_back({{"order", n}, {"orthonormality_error", ortho.max_abs_error},
                      {"rotation_error", rot}, {"seconds", secs}});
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

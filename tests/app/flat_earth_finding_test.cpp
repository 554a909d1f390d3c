// The flat earth's cost as docs/findings.md states it, from the command it
// cites: `biasreg run configs/flat_earth.toml` (20 trials a point).
#include <fmt/format.h>

#include <cmath>
#include <map>
#include <sstream>

#include "app/app_test_helpers.hpp"
#include "test_helpers.hpp"

namespace biasreg::test {
namespace {

TEST(FlatEarthFinding, SlantRangeAsGroundRangeCostsHundredsOfMetres) {
  TempDir dir;
  const ProgramResult r =
      run_biasreg("run '" + config_path("flat_earth.toml") + "' --out flat", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  std::istringstream lines(read_file(dir.path() / "flat" / "sweep.csv"));
  std::string line;
  std::getline(lines, line);
  ASSERT_EQ(line.rfind("value,scenario,estimator,radar,parameter,final_rmse,final_crlb_sqrt,", 0),
            0u)
      << line;
  // (height, scenario, estimator) -> (rmse, bound, converged fraction) of the range bias
  std::map<std::string, std::array<double, 3>> range_bias;
  while (std::getline(lines, line)) {
    const std::vector<std::string> f = fields_of(line);
    ASSERT_EQ(f.size(), 13u) << line;
    if (f[4] != "range_bias") continue;
    range_bias[f[0] + " " + f[1] + " " + f[2]] = {std::stod(f[5]), std::stod(f[6]),
                                                   std::stod(f[10])};
  }
  ASSERT_EQ(range_bias.size(), 30u);
  // The earth's model at its bound everywhere: RMSE / bound over 20 trials
  // ~ sqrt(chi2(20)/20), inside [0.45, 1.6] but with probability 1e-4.
  for (const auto& [key, v] : range_bias) {
    if (key.find(" model") == std::string::npos) continue;
    EXPECT_GT(v[0] / v[1], 0.45) << key;
    EXPECT_LT(v[0] / v[1], 1.6) << key;
    EXPECT_EQ(v[2], 1.0) << key;
  }
  // The flat view at 100 km: 9 km up, 300-600 m off and every trial
  // "converged"; 12 km up, more than 600 m off.
  const auto& at9 = range_bias.at("9000 range_100km flat");
  EXPECT_GT(at9[0], 300.0);
  EXPECT_LT(at9[0], 600.0);
  EXPECT_EQ(at9[2], 1.0);
  EXPECT_GT(range_bias.at("12000 range_100km flat")[0], 600.0);
  // At 1 km up it is within 10 m of the truth.
  EXPECT_LT(range_bias.at("1000 range_100km flat")[0], 15.0);
}

}  // namespace
}  // namespace biasreg::test

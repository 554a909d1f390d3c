// What made a result and the page that shows it: summary.json's and the
// estimate JSON's "provenance", DIR/config.toml, and DIR/report.html.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <cctype>
#include <string>

#include "app/app_test_helpers.hpp"
#include "app/io/html_report.hpp"
#include "test_helpers.hpp"

namespace biasreg::test {
namespace {

// Table values of the chi-square distribution with 2 degrees of freedom, and
// for many trials the normal approximation of chi2_{N d} / N (mean d,
// variance 2 d / N): within 2 % at N d = 2000.
TEST(Report, NeesBandIsTheChiSquareInterval) {
  const auto one = app::nees_band(1, 2);
  EXPECT_NEAR(one.first, 0.0506, 1e-4);
  EXPECT_NEAR(one.second, 7.3778, 1e-4);
  const auto many = app::nees_band(1000, 2);
  const double half = 1.959964 * std::sqrt(2.0 * 2.0 / 1000.0);
  EXPECT_NEAR(many.first, 2.0 - half, 0.02 * half);
  EXPECT_NEAR(many.second, 2.0 + half, 0.02 * half);
  EXPECT_TRUE(std::isnan(app::nees_band(0, 2).first));
}

// The first line of `biasreg --version`: "biasreg VERSION (build B)".
std::pair<std::string, std::string> version_and_build(const TempDir& dir) {
  const ProgramResult v = run_biasreg("--version", dir);
  std::string line = v.out;
  if (!line.empty() && line.back() == '\n') line.pop_back();
  const std::string head = "biasreg ", build = " (build ";
  const std::size_t space = line.find(build);
  if (v.status != 0 || line.rfind(head, 0) != 0 || space == std::string::npos ||
      line.back() != ')') {
    return {"?", v.out};
  }
  return {line.substr(head.size(), space - head.size()),
          line.substr(space + build.size(), line.size() - space - build.size() - 1)};
}

// "YYYY-MM-DDTHH:MM:SSZ": digits where the pattern has 'd'.
bool iso_utc(const std::string& text) {
  const std::string pattern = "dddd-dd-ddTdd:dd:ddZ";
  if (text.size() != pattern.size()) return false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const bool digit = std::isdigit(static_cast<unsigned char>(text[i])) != 0;
    if (pattern[i] == 'd' ? !digit : text[i] != pattern[i]) return false;
  }
  return true;
}

// A general-form run: summary.json says what made it (the same version and
// build as --version, the config's bytes, seed, trials, threads), config.toml
// is the config, and report.html is whole by itself.
TEST(Report, RunSaysWhatMadeIt) {
  TempDir dir;
  const std::string config = read_file(config_path("atc.toml"));
  // A comment that HTML would take for markup, which the page must escape.
  dir.write("atc.toml", config + "\n# <b>bold</b> & <script>x</script>\n");
  const ProgramResult r =
      run_biasreg("run atc.toml --trials 20 --threads 2 --seed 7 --out out", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "out" / "summary.json"));
  const auto& p = summary["provenance"];
  const auto [version, build] = version_and_build(dir);
  EXPECT_EQ(p["version"], version);
  EXPECT_EQ(p["build"], build);
  EXPECT_FALSE(build.empty());
  EXPECT_EQ(p["config_path"], "atc.toml");
  EXPECT_EQ(p["config_text"], read_file(dir.path() / "atc.toml"));
  EXPECT_EQ(read_file(dir.path() / "out" / "config.toml"), read_file(dir.path() / "atc.toml"));
  EXPECT_EQ(p["seed"], 7);
  EXPECT_EQ(p["trials"], 20);
  // The command line's values in place of the config's, said in both places.
  EXPECT_EQ(p["overrides"], nlohmann::json({{"run.trials", 20}, {"run.seed", 7}}));
  EXPECT_NE(read_file(dir.path() / "out" / "report.html")
                .find("Run with run.trials = 20, run.seed = 7 in place of the config"),
            std::string::npos);
  EXPECT_EQ(p["threads"], 2);
  EXPECT_EQ(p["processes"], 1);
  EXPECT_EQ(p["vector_math"], summary["vector_math"]);
  EXPECT_TRUE(iso_utc(p["date"].get<std::string>())) << p["date"];
  EXPECT_FALSE(p["host"].get<std::string>().empty());
}

// The number of non-overlapping occurrences of `what` in `text`.
std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) {
    ++n;
  }
  return n;
}

// Each estimator's NEES mark in the page is what its final NEES in
// summary.json against the chi-square band of the scenario's trials says.
// Returns how many were marked pass.
int expect_marks(const std::string& page, const nlohmann::json& scenario, std::size_t dof) {
  const double n = scenario["trials"].get<double>();
  const boost::math::chi_squared chi2(n * static_cast<double>(dof));
  int passed = 0;
  for (const auto& [name, e] : scenario["estimators"].items()) {
    EXPECT_TRUE(e["final_nees"].is_number()) << name;
    if (!e["final_nees"].is_number()) continue;
    const double nees = e["final_nees"];
    const bool inside = nees >= boost::math::quantile(chi2, 0.025) / n &&
                        nees <= boost::math::quantile(chi2, 0.975) / n;
    passed += inside ? 1 : 0;
    // The estimator's first row, then its NEES cell's mark.
    const std::size_t row = page.find(fmt::format("\">{}</td>", name));
    EXPECT_NE(row, std::string::npos) << name;
    if (row == std::string::npos) continue;
    const std::size_t mark = page.find("class=\"", page.find("to ", row));
    EXPECT_EQ(page.substr(mark, 11), inside ? "class=\"pass" : "class=\"fail") << name << nees;
  }
  return passed;
}

// report.html: nothing from outside, the config escaped, a chart per
// estimated parameter and one of NEES per scenario, and each estimator's
// NEES mark what its final NEES against the chi-square band says.
TEST(Report, PageShowsTheRunWholeByItself) {
  TempDir dir;
  dir.write("atc.toml", read_file(config_path("atc.toml")) + "\n# <b>bold</b> & more\n");
  const ProgramResult r = run_biasreg("run atc.toml --trials 20 --out out", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string page = read_file(dir.path() / "out" / "report.html");
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "out" / "summary.json"));
  EXPECT_EQ(page.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(page.find("# &lt;b&gt;bold&lt;/b&gt; &amp; more"), std::string::npos);
  EXPECT_EQ(page.find("<b>bold"), std::string::npos);
  // Self-contained: no script, and the only URL is SVG's namespace name.
  EXPECT_EQ(page.find("<script"), std::string::npos);
  EXPECT_EQ(count(page, "http"), count(page, "xmlns=\"http://www.w3.org/2000/svg\""));
  EXPECT_EQ(page.find("src="), std::string::npos);
  // 20 trials: an efficiency's spread 1 / sqrt(40), said beside the table.
  EXPECT_NE(page.find("from 20 trials is itself uncertain by about &plusmn;16 %"),
            std::string::npos);
  const auto& scenario = summary["scenarios"][0];
  const std::size_t parameters = scenario["estimators"].begin().value()["parameters"].size();
  EXPECT_EQ(count(page, "<svg"), parameters + 1);
  expect_marks(page, scenario, parameters);
}

// The paper form gets the same: provenance, config.toml, a report with the
// paper's bound named.
TEST(Report, PaperFormToo) {
  TempDir dir;
  const ProgramResult r =
      run_biasreg("run '" + config_path("quick.toml") + "' --trials 10 --out out", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto summary = nlohmann::json::parse(read_file(dir.path() / "out" / "summary.json"));
  EXPECT_EQ(summary["provenance"]["config_text"], read_file(config_path("quick.toml")));
  EXPECT_EQ(read_file(dir.path() / "out" / "config.toml"), read_file(config_path("quick.toml")));
  const std::string page = read_file(dir.path() / "out" / "report.html");
  EXPECT_NE(page.find("Cramer-Rao bound (C1)"), std::string::npos);
  // Three scenarios of two biases: three charts each.
  EXPECT_EQ(count(page, "<svg"), 9u);
  // Taylor's covariance ignores the conversion's bias: its NEES fails the band.
  int passed = 0;
  for (const auto& scenario : summary["scenarios"]) passed += expect_marks(page, scenario, 2);
  EXPECT_LT(passed, 6);
}

// An estimate says what made it too: version, build, the data and the sensors.
TEST(Report, EstimateSaysWhatMadeIt) {
  TempDir dir;
  const ProgramResult r =
      run_biasreg("estimate --input '" + data_path("sample_paper_cv.csv") + "'", dir);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto doc = nlohmann::json::parse(r.out);
  const auto [version, build] = version_and_build(dir);
  EXPECT_EQ(doc["provenance"]["version"], version);
  EXPECT_EQ(doc["provenance"]["build"], build);
  EXPECT_EQ(doc["provenance"]["input_path"], data_path("sample_paper_cv.csv"));
  EXPECT_FALSE(doc["provenance"].contains("trials"));  // not a Monte Carlo
}

}  // namespace
}  // namespace biasreg::test

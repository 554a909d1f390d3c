#include "app/io/html_report.hpp"

#include <fmt/format.h>

#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <numbers>

#include "app/io/svg_chart.hpp"
#include "model/registration_setup.hpp"

namespace biasreg::app {

std::pair<double, double> nees_band(long trials, int dof) {
  if (trials < 1 || dof < 1) return {std::nan(""), std::nan("")};
  const double n = static_cast<double>(trials);
  const boost::math::chi_squared chi2(n * dof);
  return {boost::math::quantile(chi2, 0.025) / n, boost::math::quantile(chi2, 0.975) / n};
}

namespace {

// A bias as the report shows it: its factor from SI and its unit.
struct Shown {
  double factor;
  const char* unit;
};
Shown shown(model::BiasKind kind, bool earth) {
  switch (kind) {
    case model::BiasKind::range_bias: return {1.0, "m"};
    case model::BiasKind::bearing_bias:
      return earth ? Shown{180.0 / std::numbers::pi, "deg"} : Shown{1e3, "mrad"};
    case model::BiasKind::range_gain: return earth ? Shown{1852.0, "m/NM"} : Shown{1e3, "m/km"};
    case model::BiasKind::time_bias: return {1.0, "s"};
  }
  return {1.0, ""};
}

// The bound an estimator is measured against at evaluation k: the paper's
// Cramer-Rao bound (C1) in the paper form, G4 otherwise; its variance.
double bound_variance(const GeneralScenarioResult& s, std::size_t k, int b) {
  if (s.steps) return s.steps->crlb_variance[k][b];
  return s.bound_variance[k][b];
}
const char* bound_words(const GeneralScenarioResult& s) {
  return s.steps ? "Cramer-Rao bound (C1)" : "Cramer-Rao bound, motions known (G4)";
}

std::string cell(double v) {
  return std::isfinite(v) ? fmt::format("{:.4g}", v) : std::string("&ndash;");
}

double final_nees(const GeneralEstimatorResult& e) {
  const GeneralEvaluationStats& last = e.evaluations.back();
  return last.nees.count() > 0 ? last.nees.mean()[0] : std::nan("");
}

// The NEES check's words and class.
std::pair<const char*, const char*> nees_mark(double nees, std::pair<double, double> band) {
  if (!std::isfinite(nees)) return {"no covariance", "none"};
  if (nees < band.first) return {"fail (too low: pessimistic)", "fail"};
  if (nees > band.second) return {"fail (too high: overconfident)", "fail"};
  return {"pass", "pass"};
}

std::string parameter_words(const GeneralScenarioResult& s, const model::BiasParameter& p) {
  return fmt::format("{} {}", s.truth.radars[static_cast<std::size_t>(p.radar)].name,
                     s.truth.bias_name(p.kind));
}

std::string scenario_table(const GeneralScenarioResult& s) {
  const model::ParameterLayout layout(s.truth);
  const std::size_t last = s.times_s.size() - 1;
  std::string t = fmt::format(
      "<table><tr><th>estimator</th><th>parameter</th><th>final RMSE</th><th>{}</th>"
      "<th>efficiency (RMSE / bound)</th><th>final NEES</th><th>95 % band</th>"
      "<th>NEES check</th><th>converged</th></tr>\n",
      bound_words(s));
  for (const GeneralEstimatorResult& e : s.estimators) {
    const GeneralEvaluationStats& st = e.evaluations.back();
    const double nees = final_nees(e);
    const auto band = nees_band(st.nees.count(), layout.bias_count());
    const auto [words, mark] = nees_mark(nees, band);
    const int rows = layout.bias_count();
    for (int b = 0; b < rows; ++b) {
      const model::BiasParameter& p = layout.biases()[static_cast<std::size_t>(b)];
      const Shown u = shown(p.kind, s.truth.world.earth);
      const double rmse = std::sqrt(st.error[static_cast<std::size_t>(b)].mean_square()[0]);
      const double bound = std::sqrt(bound_variance(s, last, b));
      t += fmt::format("<tr>{}<td>{}</td><td>{} {}</td><td>{} {}</td><td>{}</td>",
                       b == 0 ? fmt::format("<td rowspan=\"{}\">{}</td>", rows,
                                            html_escape(e.name))
                              : std::string(),
                       html_escape(parameter_words(s, p)), cell(u.factor * rmse), u.unit,
                       cell(u.factor * bound), u.unit, cell(rmse / bound));
      if (b == 0) {
        t += fmt::format(
            "<td rowspan=\"{0}\">{1}</td><td rowspan=\"{0}\">{2} to {3}</td>"
            "<td rowspan=\"{0}\" class=\"{4}\">{5}</td><td rowspan=\"{0}\">{6} of {7}</td>",
            rows, cell(nees), cell(band.first), cell(band.second), mark, words, st.converged,
            s.trials);
      }
      t += "</tr>\n";
    }
  }
  // An efficiency's own spread: RMSE^2 / bound^2 ~ chi2_N / N at the bound.
  return t + fmt::format("</table>\n<p>An efficiency from {} trials is itself uncertain by "
                         "about &plusmn;{:.0f} % (1 / sqrt(2 N)); the NEES band is the 95 % "
                         "interval of a consistent estimator's mean NEES.</p>\n",
                         s.trials, 100.0 / std::sqrt(2.0 * static_cast<double>(s.trials)));
}

// RMSE over time of one parameter, every estimator, and its bound.
Chart rmse_chart(const GeneralScenarioResult& s, const model::BiasParameter& p, int b) {
  const Shown u = shown(p.kind, s.truth.world.earth);
  Chart c;
  c.title = fmt::format("{}: RMSE of {}", s.name, parameter_words(s, p));
  c.x_label = "time [s]";
  c.y_label = fmt::format("RMSE [{}]", *u.unit != '\0' ? u.unit : "1");
  c.log_y = true;
  for (const GeneralEstimatorResult& e : s.estimators) {
    ChartSeries line{e.name, s.times_s, {}, false};
    for (const GeneralEvaluationStats& st : e.evaluations) {
      line.y.push_back(u.factor * std::sqrt(st.error[static_cast<std::size_t>(b)].mean_square()[0]));
    }
    c.series.push_back(std::move(line));
  }
  ChartSeries bound{fmt::format("square root of the {}", bound_words(s)), s.times_s, {}, true};
  for (std::size_t k = 0; k < s.times_s.size(); ++k) {
    bound.y.push_back(u.factor * std::sqrt(bound_variance(s, k, b)));
  }
  c.series.push_back(std::move(bound));
  return c;
}

Chart nees_chart(const GeneralScenarioResult& s) {
  const model::ParameterLayout layout(s.truth);
  Chart c;
  c.title = fmt::format("{}: NEES over time ({} biases)", s.name, layout.bias_count());
  c.x_label = "time [s]";
  c.y_label = "mean NEES [1]";
  long trials = 0;
  for (const GeneralEstimatorResult& e : s.estimators) {
    ChartSeries line{e.name, s.times_s, {}, false};
    for (const GeneralEvaluationStats& st : e.evaluations) {
      line.y.push_back(st.nees.count() > 0 ? st.nees.mean()[0] : std::nan(""));
    }
    trials = std::max(trials, e.evaluations.back().nees.count());
    c.series.push_back(std::move(line));
  }
  const auto band = nees_band(trials, layout.bias_count());
  if (std::isfinite(band.first)) {
    c.band = band;
    c.band_label = fmt::format("95 % band for {} trials", trials);
  }
  return c;
}

std::string scenario_section(const GeneralScenarioResult& s, int& chart_index) {
  std::string out = fmt::format("<h2>Scenario {}</h2>\n<p>{} trials, {} evaluations, {} reports "
                                "per trial.</p>\n",
                                html_escape(s.name), s.trials, s.times_s.size(), s.reports);
  out += scenario_table(s);
  out += "<div class=\"charts\">\n";
  const model::ParameterLayout layout(s.truth);
  for (int b = 0; b < layout.bias_count(); ++b) {
    out += svg_chart(rmse_chart(s, layout.biases()[static_cast<std::size_t>(b)], b),
                     chart_index++);
    out += "\n";
  }
  out += svg_chart(nees_chart(s), chart_index++);
  return out + "\n</div>\n";
}

std::string provenance_table(const nlohmann::ordered_json& p) {
  std::string t = "<table class=\"facts\">\n";
  for (const auto& [key, value] : p.items()) {
    if (key == "config_text" || key == "overrides") continue;
    const std::string text = value.is_string() ? value.get<std::string>() : value.dump();
    t += fmt::format("<tr><th>{}</th><td>{}</td></tr>\n", html_escape(key), html_escape(text));
  }
  return t + "</table>\n";
}

std::string warnings_section(const std::vector<GeneralScenarioResult>& results) {
  std::string items;
  for (const GeneralScenarioResult& s : results) {
    const std::string weak = weak_direction_warning(s);
    if (!weak.empty()) items += fmt::format("<li>{}</li>\n", html_escape(weak));
    for (const GeneralEstimatorResult& e : s.estimators) {
      const long converged = e.evaluations.back().converged;
      if (converged < s.trials) {
        items += fmt::format("<li>scenario {}: {} converged in {} of {} trials (converged: the fit "
                             "passed its goodness-of-fit test)</li>\n",
                             html_escape(s.name), html_escape(e.name), converged, s.trials);
      }
    }
  }
  if (items.empty()) return "<h2>Warnings</h2>\n<p>None.</p>\n";
  return fmt::format("<h2>Warnings</h2>\n<ul class=\"warnings\">\n{}</ul>\n", items);
}

constexpr const char* kStyle =
    "body{font-family:sans-serif;max-width:1340px;margin:1em auto;padding:0 1em;color:#222}"
    "table{border-collapse:collapse;margin:.5em 0 1em}th,td{border:1px solid #bbb;"
    "padding:3px 7px;text-align:left;font-size:13px}th{background:#eee}"
    ".pass{background:#d8f0d8}.fail{background:#f6d2d2}.none{background:#eee}"
    ".charts{display:flex;flex-wrap:wrap;gap:8px}.charts svg{width:640px;max-width:100%;"
    "border:1px solid #ddd}pre{background:#f6f6f6;padding:.6em;overflow:auto}"
    ".warnings li{color:#8a4b00}";

}  // namespace

std::string html_report(const nlohmann::ordered_json& summary,
                        const std::vector<GeneralScenarioResult>& results) {
  const nlohmann::ordered_json& p = summary.at("provenance");
  const std::string config = summary.value("config", std::string("(a config given in memory)"));
  std::string page = fmt::format(
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
      "<title>biasreg run: {0}</title><style>{1}</style></head><body>\n"
      "<h1>biasreg run: {0}</h1>\n<h2>What made it</h2>\n{2}",
      html_escape(config), kStyle, provenance_table(p));
  page += warnings_section(results);
  int chart_index = 0;
  for (const GeneralScenarioResult& s : results) page += scenario_section(s, chart_index);
  if (summary.contains("sweep")) {
    page += "<p>This run also swept a parameter: its results are in sweep.csv.</p>\n";
  }
  std::string overrides;
  const nlohmann::ordered_json given = p.value("overrides", nlohmann::ordered_json::object());
  for (const auto& [key, value] : given.items()) {
    overrides += fmt::format("{}{} = {}", overrides.empty() ? "" : ", ", key, value.dump());
  }
  page += fmt::format("<h2>The config</h2>\n{}<pre>{}</pre>\n</body></html>\n",
                      overrides.empty()
                          ? std::string()
                          : fmt::format("<p>Run with {} in place of the config's values.</p>\n",
                                        html_escape(overrides)),
                      html_escape(p.value("config_text", std::string())));
  return page;
}

}  // namespace biasreg::app

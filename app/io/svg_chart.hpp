// Line charts as inline SVG for the run's report (report.html): no script, no
// font or file from outside, so the page is whole by itself.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace biasreg::app {

/// One line: points (x, y); a non-finite y breaks the line there.
struct ChartSeries {
  std::string label;
  std::vector<double> x, y;
  bool reference = false;  ///< a bound or truth: drawn black and dashed
};

struct Chart {
  std::string title;
  std::string x_label;  ///< with its unit, e.g. "time [s]"
  std::string y_label;
  bool log_y = false;
  /// A shaded band across the chart (e.g. NEES's 95 % interval) and its label.
  std::optional<std::pair<double, double>> band;
  std::string band_label;
  std::vector<ChartSeries> series;
};

/// The chart as an `svg` element (640 x 360 user units, scaled to its box).
/// Each estimator's line has its own colour and dash pattern, so lines that
/// coincide stay told apart; points above the y range (a linear axis is
/// capped at 5 x the band's top) are clipped and their label says so.
/// `index` makes its element ids unique in the page.
std::string svg_chart(const Chart& chart, int index);

/// `text` with &, <, >, " and ' escaped for HTML and SVG.
std::string html_escape(const std::string& text);

}  // namespace biasreg::app

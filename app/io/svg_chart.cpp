#include "app/io/svg_chart.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace biasreg::app {

std::string html_escape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

namespace {

constexpr double kWidth = 640.0, kHeight = 360.0;
constexpr double kLeft = 78.0, kRight = 16.0, kTop = 30.0, kBottom = 96.0;
constexpr std::array<const char*, 8> kColours{"#1f77b4", "#d62728", "#2ca02c", "#9467bd",
                                              "#ff7f0e", "#17becf", "#8c564b", "#e377c2"};
constexpr std::array<const char*, 4> kDashes{"", "7 3", "2 3", "9 3 2 3"};

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void take(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool empty() const { return !(lo <= hi); }
};

// 1, 2 or 5 times a power of ten, about span / 5.
double tick_step(double span) {
  const double raw = span / 5.0;
  const double decade = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0}) {
    if (m * decade >= raw) return m * decade;
  }
  return 10.0 * decade;
}

// The chart's value ranges and the map from values to the plot area.
struct Frame {
  Range x, y;
  bool log_y = false;
  double px(double v) const {
    const double span = x.hi > x.lo ? x.hi - x.lo : 1.0;
    return kLeft + (v - x.lo) / span * (kWidth - kLeft - kRight);
  }
  double py(double v) const {
    const double a = log_y ? std::log10(v) : v;
    const double lo = log_y ? std::log10(y.lo) : y.lo;
    const double hi = log_y ? std::log10(y.hi) : y.hi;
    const double span = hi > lo ? hi - lo : 1.0;
    return kHeight - kBottom - (a - lo) / span * (kHeight - kTop - kBottom);
  }
};

Frame frame_of(const Chart& chart) {
  Frame f;
  f.log_y = chart.log_y;
  for (const ChartSeries& s : chart.series) {
    for (double v : s.x) f.x.take(v);
    for (double v : s.y) {
      if (!chart.log_y || v > 0.0) f.y.take(v);
    }
  }
  if (chart.band) {
    f.y.take(chart.band->first);
    f.y.take(chart.band->second);
  }
  if (f.x.empty()) f.x = {0.0, 1.0};
  if (f.y.empty()) f.y = {chart.log_y ? 1.0 : 0.0, chart.log_y ? 10.0 : 1.0};
  if (chart.log_y) {
    f.y.lo = std::pow(10.0, std::floor(std::log10(f.y.lo)));
    f.y.hi = std::pow(10.0, std::ceil(std::log10(f.y.hi)));
    if (f.y.hi <= f.y.lo) f.y.hi = f.y.lo * 10.0;
  } else {
    f.y.lo = std::min(f.y.lo, 0.0);
    if (chart.band) f.y.hi = std::min(f.y.hi, 5.0 * chart.band->second);
    if (f.y.hi <= f.y.lo) f.y.hi = f.y.lo + 1.0;
    f.y.hi *= 1.05;
  }
  return f;
}

void add_axes(std::string& svg, const Chart& chart, const Frame& f) {
  const double x0 = kLeft, x1 = kWidth - kRight, y0 = kHeight - kBottom, y1 = kTop;
  svg += fmt::format(R"(<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="#444"/>)",
                     x0, y1, x1 - x0, y0 - y1);
  const double xs = tick_step(f.x.hi - f.x.lo);
  for (double v = std::ceil(f.x.lo / xs) * xs; v <= f.x.hi + 1e-9 * xs; v += xs) {
    svg += fmt::format(R"(<text x="{:.1f}" y="{}" text-anchor="middle">{:g}</text>)", f.px(v),
                       y0 + 16, v);
  }
  if (f.log_y) {
    for (double v = f.y.lo; v <= f.y.hi * 1.0001; v *= 10.0) {
      svg += fmt::format(R"(<text x="{}" y="{:.1f}" text-anchor="end">{:g}</text>)", x0 - 5,
                         f.py(v) + 4, v);
    }
  } else {
    const double ys = tick_step(f.y.hi - f.y.lo);
    for (double v = std::ceil(f.y.lo / ys) * ys; v <= f.y.hi; v += ys) {
      svg += fmt::format(R"(<text x="{}" y="{:.1f}" text-anchor="end">{:g}</text>)", x0 - 5,
                         f.py(v) + 4, std::abs(v) < 1e-12 * ys ? 0.0 : v);
    }
  }
  svg += fmt::format(R"(<text x="{}" y="{}" text-anchor="middle">{}</text>)", (x0 + x1) / 2,
                     y0 + 34, html_escape(chart.x_label));
  svg += fmt::format(
      R"~(<text transform="translate(16 {}) rotate(-90)" text-anchor="middle">{}</text>)~",
      (y0 + y1) / 2, html_escape(chart.y_label));
  svg += fmt::format(R"(<text x="{}" y="18" text-anchor="middle" font-weight="bold">{}</text>)",
                     (x0 + x1) / 2, html_escape(chart.title));
}

// How a line is drawn: a reference black and dashed; the others each their
// own colour and, in turn, dash pattern.
struct LineStyle {
  const char* colour;
  const char* dash;
};

std::vector<LineStyle> line_styles(const Chart& chart) {
  std::vector<LineStyle> styles;
  std::size_t k = 0;
  for (const ChartSeries& s : chart.series) {
    if (s.reference) {
      styles.push_back({"#000", "5 4"});
    } else {
      styles.push_back({kColours[k % kColours.size()], kDashes[k % kDashes.size()]});
      ++k;
    }
  }
  return styles;
}

// Where a line lies against the top of the y range.
enum class Above { none, partly, wholly };

// The polyline pieces of one series (broken at non-finite or, on a log axis,
// non-positive values), and where it lies against the range's top.
Above add_series(std::string& svg, const ChartSeries& s, LineStyle style, const Frame& f) {
  bool above = false, below = false;
  std::string points;
  const auto flush = [&] {
    if (points.empty()) return;
    svg += fmt::format(R"(<polyline fill="none" stroke="{}" stroke-width="1.8" )"
                       R"(stroke-dasharray="{}" points="{}"/>)",
                       style.colour, style.dash, points);
    points.clear();
  };
  for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
    const double v = s.y[i];
    if (!std::isfinite(v) || !std::isfinite(s.x[i]) || (f.log_y && v <= 0.0)) {
      flush();
      continue;
    }
    above = above || v > f.y.hi;
    below = below || v <= f.y.hi;
    points += fmt::format("{:.1f},{:.1f} ", f.px(s.x[i]), f.py(v));
  }
  flush();
  if (!above) return Above::none;
  return below ? Above::partly : Above::wholly;
}

void add_legend(std::string& svg, const Chart& chart, const std::vector<LineStyle>& styles,
                const std::vector<Above>& above) {
  double x = kLeft, y = kHeight - kBottom + 52;
  // An entry: its swatch drawn at (x, y) once the row is known, then its label.
  const auto entry = [&](const std::string& label, const auto& swatch) {
    const double width = 34.0 + 6.5 * static_cast<double>(label.size());
    if (x + width > kWidth - kRight) {
      x = kLeft;
      y += 16;
    }
    svg += swatch(x, y);
    svg += fmt::format(R"(<text x="{:.1f}" y="{:.1f}">{}</text>)", x + 28, y + 4,
                       html_escape(label));
    x += width;
  };
  if (chart.band) {
    entry(chart.band_label, [](double at_x, double at_y) {
      return fmt::format(R"(<rect x="{:.1f}" y="{:.1f}" width="22" height="9" fill="#9c9"/>)",
                         at_x, at_y - 4);
    });
  }
  for (std::size_t i = 0; i < chart.series.size(); ++i) {
    const std::string& label = chart.series[i].label;
    const std::string text = above[i] == Above::wholly   ? fmt::format("{} (above the axis)", label)
                             : above[i] == Above::partly ? fmt::format("{} (partly above the axis)", label)
                                                         : label;
    entry(text, [&](double at_x, double at_y) {
      return fmt::format(R"(<line x1="{:.1f}" y1="{:.1f}" x2="{:.1f}" y2="{:.1f}" stroke="{}" )"
                         R"(stroke-width="1.8" stroke-dasharray="{}"/>)",
                         at_x, at_y, at_x + 22, at_y, styles[i].colour, styles[i].dash);
    });
  }
}

}  // namespace

std::string svg_chart(const Chart& chart, int index) {
  const Frame f = frame_of(chart);
  std::string svg = fmt::format(
      R"(<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {} {}" role="img" )"
      R"(font-family="sans-serif" font-size="11"><title>{}</title>)",
      kWidth, kHeight, html_escape(chart.title));
  if (chart.band) {
    const double top = f.py(std::min(chart.band->second, f.y.hi));
    svg += fmt::format(R"(<rect x="{}" y="{:.1f}" width="{}" height="{:.1f}" fill="#9c9" )"
                       R"(fill-opacity="0.45"/>)",
                       kLeft, top, kWidth - kLeft - kRight, f.py(chart.band->first) - top);
  }
  svg += fmt::format(
      R"(<clipPath id="plot{}"><rect x="{}" y="{}" width="{}" height="{}"/></clipPath>)", index,
      kLeft, kTop, kWidth - kLeft - kRight, kHeight - kTop - kBottom);
  svg += fmt::format(R"~(<g clip-path="url(#plot{})">)~", index);
  const std::vector<LineStyle> styles = line_styles(chart);
  std::vector<Above> above;
  for (std::size_t i = 0; i < chart.series.size(); ++i) {
    above.push_back(add_series(svg, chart.series[i], styles[i], f));
  }
  svg += "</g>";
  add_axes(svg, chart, f);
  add_legend(svg, chart, styles, above);
  svg += "</svg>";
  return svg;
}

}  // namespace biasreg::app

// DESIGN G5: the observability problem of a setup, in words.
#include "app/config/observability.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "estimators/registration_bound.hpp"

namespace biasreg::app {

namespace {

// The bias that carries a real share of the direction (at least half of its
// largest component), the largest such; -1 when the direction is the
// targets'.
int blamed_bias(const model::ParameterLayout& layout, const Eigen::VectorXd& direction) {
  const double largest = direction.cwiseAbs().maxCoeff();
  int bias = -1;
  double best = 0.0;
  for (int i = 0; i < layout.bias_count(); ++i) {
    const double size = std::abs(direction[i]);
    if (size >= 0.5 * largest && size > best) {
      best = size;
      bias = i;
    }
  }
  return bias;
}

// Why bias `bias` is not observable along d, in words.
std::string why_not(const model::ParameterLayout& layout, const est::UnobservableDirection& d,
                    int bias) {
  if (d.eigenvalue == 0.0) {
    std::string why = "no report depends on it";
    if (layout.biases()[static_cast<std::size_t>(bias)].kind == model::BiasKind::time_bias) {
      why += " (a time bias needs a moving target)";
    }
    return why;
  }
  std::vector<std::string> others;
  for (int i : d.parameters) {
    if (i != bias) others.push_back(layout.name(i));
  }
  if (others.empty()) {
    return fmt::format("the data leave it undetermined (eigenvalue {:.1e} of the scaled "
                       "information)",
                       d.eigenvalue);
  }
  return fmt::format("it cannot be told apart from {} (eigenvalue {:.1e} of the scaled "
                     "information)",
                     fmt::join(others, ", "), d.eigenvalue);
}

// The other directions, each by its largest bias component (not `bias`).
std::vector<std::string> other_directions(const model::ParameterLayout& layout,
                                          const std::vector<est::UnobservableDirection>& all,
                                          int bias) {
  std::vector<std::string> also;
  for (std::size_t k = 1; k < all.size(); ++k) {
    int leader = -1;
    double size = 0.0;
    for (int i = 0; i < layout.bias_count(); ++i) {
      if (std::abs(all[k].direction[i]) > size) {
        size = std::abs(all[k].direction[i]);
        leader = i;
      }
    }
    if (leader >= 0 && leader != bias) also.push_back(layout.name(leader));
  }
  return also;
}

}  // namespace

std::string observability_problem(const model::RegistrationSetup& setup,
                                  std::span<const model::Report> reports, int& radar) {
  return observability_problem(setup, est::unobservable_directions(setup, reports), radar);
}

std::string observability_problem(const model::RegistrationSetup& setup,
                                  const std::vector<est::UnobservableDirection>& directions,
                                  int& radar) {
  if (directions.empty()) return {};
  const model::ParameterLayout layout(setup);
  const est::UnobservableDirection& d = directions.front();
  const int bias = blamed_bias(layout, d.direction);
  if (bias < 0) {
    radar = -1;
    return fmt::format(
        "{} is not observable: {} (eigenvalue {:.1e} of the scaled information)",
        layout.name(d.parameters.front()),
        d.eigenvalue == 0.0 ? "no report depends on it" : "the reports leave it undetermined",
        d.eigenvalue);
  }
  const model::BiasParameter& b = layout.biases()[static_cast<std::size_t>(bias)];
  radar = b.radar;
  std::string why = why_not(layout, d, bias);
  const std::vector<std::string> also = other_directions(layout, directions, bias);
  if (!also.empty()) {
    why += fmt::format("; {} more direction(s) are not observable either, led by {}", also.size(),
                       fmt::join(also, ", "));
  }
  return fmt::format("radar '{}': parameter '{}' is not observable: {}",
                     setup.radars[static_cast<std::size_t>(b.radar)].name,
                     setup.bias_name(b.kind), why);
}

}  // namespace biasreg::app

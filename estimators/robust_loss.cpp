// DESIGN D6: robust losses, their weights and the gate.
#include "estimators/robust_loss.hpp"

#include <cmath>
#include <optional>
#include <sstream>


namespace biasreg::est {

bool parse_loss_kind(std::string_view name, LossKind& kind) {
  if (name == "squared") {
    kind = LossKind::squared;
  } else if (name == "huber") {
    kind = LossKind::huber;
  } else if (name == "cauchy") {
    kind = LossKind::cauchy;
  } else {
    return false;
  }
  return true;
}

std::string_view to_string(LossKind kind) {
  switch (kind) {
    case LossKind::huber:
      return "huber";
    case LossKind::cauchy:
      return "cauchy";
    case LossKind::squared:
      break;
  }
  return "squared";
}

double RobustLoss::rho(double s) const {
  const double c2 = scale * scale;
  switch (kind) {
    case LossKind::huber:
      return s <= c2 ? s : 2.0 * scale * std::sqrt(s) - c2;
    case LossKind::cauchy:
      return c2 * std::log1p(s / c2);
    case LossKind::squared:
      break;
  }
  return s;
}

double RobustLoss::weight(double s) const {
  const double c2 = scale * scale;
  switch (kind) {
    case LossKind::huber:
      return s <= c2 ? 1.0 : scale / std::sqrt(s);
    case LossKind::cauchy:
      return 1.0 / (1.0 + s / c2);
    case LossKind::squared:
      break;
  }
  return 1.0;
}

std::vector<std::pair<std::string, std::string>> RobustLoss::settings() const {
  if (!robust()) return {};
  auto text = [](double value) {
    std::ostringstream out;
    out << value;
    return out.str();
  };
  return {{"loss", std::string(to_string(kind))},
          {"loss_scale", text(scale)},
          {"gate_sigma", text(gate_sigma)}};
}

RobustLoss read_loss_options(OptionReader& reader) {
  RobustLoss loss;
  loss.kind = reader.choice("loss", LossKind::squared, parse_loss_kind, "squared, huber, cauchy");
  const std::optional<double> scale = reader.number("loss_scale");
  if (scale && !loss.robust()) {
    reader.fail("loss_scale", "the squared loss has no scale: it needs loss = \"huber\" or "
                              "\"cauchy\"");
  }
  loss.scale = scale.value_or(kDefaultLossScale);
  if (!(loss.scale >= 0.1 && loss.scale <= 1e3)) {
    reader.fail("loss_scale", "must be in [0.1, 1000] sigmas");
  }
  const std::optional<double> gate = reader.number("gate_sigma");
  if (gate && !loss.robust()) {
    reader.fail("gate_sigma", "the gate follows a robust first fit: it needs loss = \"huber\" or "
                              "\"cauchy\"");
  }
  loss.gate_sigma = loss.robust() ? gate.value_or(kDefaultGateSigma) : 0.0;
  if (loss.gate_sigma != 0.0 && !(loss.gate_sigma >= 1.0 && loss.gate_sigma <= 1e6)) {
    reader.fail("gate_sigma", "must be 0 (no gate) or in [1, 1e6] sigmas");
  }
  return loss;
}

}  // namespace biasreg::est

// Names of the solver variants (DESIGN 6, `--solver`).
#include "estimators/bias_solver.hpp"

namespace biasreg::est {

bool parse_solver_kind(std::string_view name, SolverKind& kind) {
  if (name == "gauss-newton")
    kind = SolverKind::gauss_newton;
  else if (name == "levenberg-marquardt")
    kind = SolverKind::levenberg_marquardt;
  else if (name == "steepest-descent")
    kind = SolverKind::steepest_descent;
  else
    return false;
  return true;
}

std::string_view to_string(SolverKind kind) {
  switch (kind) {
    case SolverKind::gauss_newton:
      return "gauss-newton";
    case SolverKind::levenberg_marquardt:
      return "levenberg-marquardt";
    case SolverKind::steepest_descent:
      return "steepest-descent";
  }
  return "unknown";
}

}  // namespace biasreg::est

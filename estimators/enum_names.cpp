// Names of the estimators' variant axes and statuses (DESIGN 6).
#include "estimators/enum_names.hpp"

#include "estimators/bias_solver.hpp"
#include "estimators/observation.hpp"
#include "estimators/wnls.hpp"

namespace biasreg::est {
namespace {

constexpr std::array<Named<SolverKind>, 3> kSolvers{{
    {"gauss-newton", SolverKind::gauss_newton},
    {"levenberg-marquardt", SolverKind::levenberg_marquardt},
    {"steepest-descent", SolverKind::steepest_descent},
}};
constexpr std::array<Named<Conversion>, 4> kConversions{{
    {"conditional", Conversion::conditional},
    {"classical", Conversion::classical},
    {"unbiased", Conversion::unbiased},
    {"posterior", Conversion::posterior},
}};
constexpr std::array<Named<Weighting>, 2> kWeightings{{
    {"measured", Weighting::measured},
    {"corrected", Weighting::corrected},
}};
constexpr std::array<Named<Status>, 6> kStatuses{{
    {"converged", Status::converged},
    {"max-iterations", Status::max_iterations},
    {"singular", Status::singular},
    {"non-physical", Status::non_physical},
    {"poor-fit", Status::poor_fit},
    {"weak-geometry", Status::weak_geometry},
}};

}  // namespace

bool parse_solver_kind(std::string_view name, SolverKind& kind) {
  return parse_named(kSolvers, name, kind);
}
std::string_view to_string(SolverKind kind) { return name_of(kSolvers, kind); }

bool parse_conversion(std::string_view name, Conversion& conversion) {
  return parse_named(kConversions, name, conversion);
}
std::string_view to_string(Conversion conversion) { return name_of(kConversions, conversion); }
std::string conversion_names(std::string_view separator) {
  return joined_names(kConversions, separator);
}

bool parse_weighting(std::string_view name, Weighting& weighting) {
  return parse_named(kWeightings, name, weighting);
}
std::string_view to_string(Weighting weighting) { return name_of(kWeightings, weighting); }

std::string_view to_string(Status status) { return name_of(kStatuses, status); }

}  // namespace biasreg::est

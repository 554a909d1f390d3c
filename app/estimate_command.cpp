#include "app/estimate_command.hpp"

#include <nlohmann/json.hpp>

#include "app/observation_csv.hpp"

namespace biasreg::app {

void run_estimate(const EstimateRequest& request, std::ostream& out) {
  const std::vector<est::Observation> rows = read_observations(request.input_path);
  const est::BiasEstimate result = estimate_batch(request.estimator, rows, request.noise);
  const auto& c = result.covariance;
  nlohmann::ordered_json doc;
  doc["estimator"] = request.estimator.name;
  doc["range_bias_m"] = result.bias[0];
  doc["bearing_bias_rad"] = result.bias[1];  // wrapped to (-pi, pi] by every estimator
  doc["covariance"] = {{c(0, 0), c(0, 1)}, {c(1, 0), c(1, 1)}};
  doc["iterations"] = result.iterations;
  doc["converged"] = result.status == est::Status::converged;
  doc["status"] = est::to_string(result.status);
  doc["final_cost"] = result.final_cost;
  doc["steps"] = rows.size();
  if (request.estimator.kind == EstimatorKind::wnls) {
    doc["solver"] = est::to_string(request.estimator.wnls.solver.kind);
    doc["conversion"] = est::to_string(request.estimator.wnls.conversion);
    doc["weights"] = est::to_string(request.estimator.wnls.weights);
  }
  out << doc.dump(2) << '\n';
}

}  // namespace biasreg::app

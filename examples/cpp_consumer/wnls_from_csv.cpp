// Estimates the range and bearing biases of a recorded paper-form CSV
// (time_s,range_m,bearing_rad,gps_x_m,gps_y_m) with the library's WNLS, linked
// from the installed package.  Usage: wnls_from_csv DATA.csv
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <biasreg/estimators/wnls.hpp>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: wnls_from_csv DATA.csv\n";
    return 2;
  }
  std::ifstream in(argv[1]);
  std::string line;
  if (!in || !std::getline(in, line)) {
    std::cerr << argv[1] << ": cannot read\n";
    return 2;
  }
  std::vector<biasreg::est::Observation> rows;
  while (std::getline(in, line)) {
    std::istringstream fields(line);
    std::string cell;
    double v[5];
    int n = 0;
    while (n < 5 && std::getline(fields, cell, ',')) v[n++] = std::stod(cell);
    if (n != 5) continue;
    rows.push_back({v[0], v[1], v[2], Eigen::Vector2d(v[3], v[4])});
  }
  const biasreg::est::SensorNoise noise{1.0, 0.01, 10.0};
  const biasreg::est::BiasEstimate r = biasreg::est::estimate_wnls(rows, noise, {});
  std::printf("range_bias_m %.17g\nbearing_bias_rad %.17g\nsteps %zu\n", r.bias[0], r.bias[1],
              rows.size());
  return r.status == biasreg::est::Status::converged ? 0 : 1;
}

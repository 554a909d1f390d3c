# The Monte-Carlo runner and the `biasreg` command: they join sim/ and estimators/.
add_library(biasreg_app
  estimate_command.cpp
  estimator_spec.cpp
  general_config.cpp
  general_monte_carlo.cpp
  input_error.cpp
  monte_carlo.cpp
  observation_csv.cpp
  report_csv.cpp
  run_command.cpp
  run_config.cpp
  run_output.cpp)
add_library(biasreg::app ALIAS biasreg_app)
target_include_directories(biasreg_app PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                            $<INSTALL_INTERFACE:include/biasreg>)
target_link_libraries(biasreg_app
  PUBLIC biasreg::sim biasreg::estimators fmt::fmt nlohmann_json::nlohmann_json
         tomlplusplus::tomlplusplus OpenMP::OpenMP_CXX
  PRIVATE biasreg_flags)

add_executable(biasreg main.cpp)
target_link_libraries(biasreg PRIVATE biasreg::app CLI11::CLI11 biasreg_flags)

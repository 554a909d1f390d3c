# The Monte-Carlo runner and the `biasreg` command: they join sim/ and estimators/.
# Rooms by job: config/ (the TOML configs and estimator options), run/ (the
# Monte-Carlo runners, blocks, checkpoints, processes), io/ (CSV readers,
# output writers, files, input errors), cli/ (the commands and main).
add_library(biasreg_app
  cli/decode_command.cpp
  cli/estimate_command.cpp
  cli/run_command.cpp
  cli/simulate_command.cpp
  config/estimator_spec.cpp
  config/general_config.cpp
  config/observability.cpp
  config/run_config.cpp
  config/toml_implementation.cpp
  config/toml_path.cpp
  io/asterix.cpp
  io/capture.cpp
  io/html_report.cpp
  io/input_error.cpp
  io/provenance.cpp
  io/recording.cpp
  io/observation_csv.cpp
  io/report_csv.cpp
  io/trajectory_csv.cpp
  io/run_output.cpp
  io/staged_directory.cpp
  io/svg_chart.cpp
  run/blocked_run.cpp
  run/checkpoint.cpp
  run/cluster.cpp
  run/general_monte_carlo.cpp
  run/nees.cpp
  run/residual_monitor.cpp
  run/step_moments.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/program_build.cpp)
# The build's description (git describe), refreshed at every build and
# rewritten only when it changes (cmake/describe_version.cmake).
add_custom_target(biasreg_describe_version
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DOUT=${CMAKE_CURRENT_BINARY_DIR}/program_build.cpp
          "-DFALLBACK=${PROJECT_VERSION} (not built from a git checkout)"
          -P ${PROJECT_SOURCE_DIR}/cmake/describe_version.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/program_build.cpp
  COMMENT "biasreg: the build's description"
  VERBATIM)
add_library(biasreg::app ALIAS biasreg_app)
add_dependencies(biasreg_app biasreg_describe_version)
target_include_directories(biasreg_app PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                            $<INSTALL_INTERFACE:include>
                                            $<INSTALL_INTERFACE:include/biasreg>)
# fmt header-only and toml++ compiled into this library (toml_implementation.cpp):
# the program then loads neither libfmt nor libtomlplusplus, nor, with the C++
# runtime linked in, libstdc++ (start-up).
target_link_libraries(biasreg_app
  PUBLIC biasreg::sim biasreg::estimators fmt::fmt-header-only nlohmann_json::nlohmann_json
         OpenMP::OpenMP_CXX
  PRIVATE biasreg_flags ${CMAKE_DL_LIBS})
target_compile_definitions(biasreg_app PUBLIC TOML_HEADER_ONLY=0)
target_compile_definitions(biasreg_app PRIVATE BIASREG_VERSION="${PROJECT_VERSION}")

# MPI as a plugin the program loads only when an MPI launcher started it
# (app/run/cluster.hpp): built when Open MPI is found, and never linked into the
# program, whose start-up and plain runs stay free of it.
set(MPI_CXX_SKIP_MPICXX ON)  # the C API only
find_package(MPI COMPONENTS CXX QUIET)
if(MPI_CXX_FOUND AND NOT BIASREG_SANITIZE)
  add_library(biasreg_mpi MODULE run/mpi_cluster.cpp)
  target_include_directories(biasreg_mpi PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(biasreg_mpi PRIVATE MPI::MPI_CXX biasreg_flags)
  set_target_properties(biasreg_mpi PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set(BIASREG_HAVE_MPI ON PARENT_SCOPE)
else()
  message(STATUS "biasreg: Open MPI not found; `mpirun biasreg run` needs libopenmpi-dev")
  set(BIASREG_HAVE_MPI OFF PARENT_SCOPE)
endif()

add_executable(biasreg cli/main.cpp)
target_link_libraries(biasreg PRIVATE biasreg::app CLI11::CLI11 biasreg_flags)
# Start-up: the C++ runtime linked in, so the loader maps and relocates fewer
# shared objects (the program starts in about 1 ms more than an empty one).
if(NOT BIASREG_SANITIZE)
  target_link_options(biasreg PRIVATE -static-libstdc++ -static-libgcc)
endif()

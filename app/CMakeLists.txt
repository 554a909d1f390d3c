# The Monte-Carlo runner and the `biasreg` command: they join sim/ and estimators/.
add_library(biasreg_app
  blocked_run.cpp
  checkpoint.cpp
  cluster.cpp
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
  run_output.cpp
  toml_implementation.cpp)
add_library(biasreg::app ALIAS biasreg_app)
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
# (app/cluster.hpp): built when Open MPI is found, and never linked into the
# program, whose start-up and plain runs stay free of it.
set(MPI_CXX_SKIP_MPICXX ON)  # the C API only
find_package(MPI COMPONENTS CXX QUIET)
if(MPI_CXX_FOUND AND NOT BIASREG_SANITIZE)
  add_library(biasreg_mpi MODULE mpi_cluster.cpp)
  target_include_directories(biasreg_mpi PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(biasreg_mpi PRIVATE MPI::MPI_CXX biasreg_flags)
  set_target_properties(biasreg_mpi PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set(BIASREG_HAVE_MPI ON PARENT_SCOPE)
else()
  message(STATUS "biasreg: Open MPI not found; `mpirun biasreg run` needs libopenmpi-dev")
  set(BIASREG_HAVE_MPI OFF PARENT_SCOPE)
endif()

add_executable(biasreg main.cpp)
target_link_libraries(biasreg PRIVATE biasreg::app CLI11::CLI11 biasreg_flags)
# Start-up: the C++ runtime linked in, so the loader maps and relocates fewer
# shared objects (the program starts in about 1 ms more than an empty one).
if(NOT BIASREG_SANITIZE)
  target_link_options(biasreg PRIVATE -static-libstdc++ -static-libgcc)
endif()

cmake_minimum_required(VERSION 3.25)
project(biasreg VERSION 0.1.0 LANGUAGES CXX)

# Build options (all prefixed BIASREG_).
option(BIASREG_BUILD_TESTS "Build the GoogleTest suite" ON)
option(BIASREG_BUILD_BENCH "Build the Google Benchmark program" ON)
option(BIASREG_NATIVE "Compile with -march=native (not portable)" OFF)
option(BIASREG_BUILD_PYTHON "Build the Python module `biasreg` (pybind11)" ON)
option(BIASREG_BUILD_FUZZ "Build the libFuzzer targets (clang only; preset fuzz)" OFF)
option(BIASREG_WERROR "Treat compiler warnings as errors (on in CI)" OFF)
set(BIASREG_SANITIZE "" CACHE STRING "Sanitizers, e.g. address,undefined")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Every dependency is a Debian package; a missing one names the package.
function(biasreg_require package debian)
  find_package(${package} ${ARGN} QUIET)
  if(NOT ${package}_FOUND)
    message(FATAL_ERROR "biasreg needs ${package}: install the Debian package '${debian}' "
                        "(apt-get install ${debian}), or run ./scripts/test.sh which does it.")
  endif()
endfunction()

biasreg_require(Eigen3 libeigen3-dev 3.4 NO_MODULE)
biasreg_require(fmt libfmt-dev)
biasreg_require(OpenMP libomp-dev)
biasreg_require(tomlplusplus libtomlplusplus-dev)
biasreg_require(CLI11 libcli11-dev)
biasreg_require(nlohmann_json nlohmann-json3-dev)
# Boost.Math's distributions (header-only): the chi-square quantile of DESIGN G8.
find_path(BIASREG_BOOST_MATH_INCLUDE boost/math/distributions/chi_squared.hpp)
if(NOT BIASREG_BOOST_MATH_INCLUDE)
  message(FATAL_ERROR "biasreg needs Boost.Math: install the Debian package 'libboost-dev'.")
endif()
# GeographicLib: every geodetic computation of the earth model (DESIGN A1-A3).
find_library(BIASREG_GEOGRAPHICLIB GeographicLib)
find_path(BIASREG_GEOGRAPHICLIB_INCLUDE GeographicLib/AzimuthalEquidistant.hpp)
if(NOT BIASREG_GEOGRAPHICLIB OR NOT BIASREG_GEOGRAPHICLIB_INCLUDE)
  message(FATAL_ERROR "biasreg needs GeographicLib: install the Debian package "
                      "'libgeographiclib-dev', or run ./scripts/test.sh which does it.")
endif()
# libpcap: ASTERIX captured as UDP in pcap or pcapng (DESIGN D4); its header
# here, the library loaded when a capture is read (app/io/capture.cpp).
find_path(BIASREG_PCAP_INCLUDE pcap/pcap.h)
if(NOT BIASREG_PCAP_INCLUDE)
  message(FATAL_ERROR "biasreg needs libpcap: install the Debian package 'libpcap-dev', or "
                      "run ./scripts/test.sh which does it.")
endif()
find_path(BIASREG_RANDOM123_INCLUDE Random123/philox.h)
if(NOT BIASREG_RANDOM123_INCLUDE)
  message(FATAL_ERROR "biasreg needs Random123: install the Debian package 'librandom123-dev'.")
endif()

# Warnings and optimisation shared by every target of the project.
add_library(biasreg_flags INTERFACE)
target_compile_options(biasreg_flags INTERFACE -Wall -Wextra -Wshadow -Wconversion
                                               $<$<CONFIG:Release>:-O3 -fno-math-errno>)
if(BIASREG_NATIVE)
  target_compile_options(biasreg_flags INTERFACE -march=native)
endif()
if(BIASREG_WERROR)
  target_compile_options(biasreg_flags INTERFACE -Werror)
endif()
if(BIASREG_SANITIZE)
  target_compile_options(biasreg_flags INTERFACE -fsanitize=${BIASREG_SANITIZE}
                                                 -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(biasreg_flags INTERFACE -fsanitize=${BIASREG_SANITIZE})
endif()

include(GNUInstallDirs)
if(BIASREG_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "BIASREG_BUILD_FUZZ needs clang++ (apt-get install clang libclang-rt-14-dev), "
                        "e.g. cmake --preset fuzz")
  endif()
  # Coverage for libFuzzer in every library; the fuzz programs add its main.
  target_compile_options(biasreg_flags INTERFACE -fsanitize=fuzzer-no-link)
endif()

add_subdirectory(model)
add_subdirectory(sim)
add_subdirectory(estimators)
add_subdirectory(app)
if(BIASREG_BUILD_PYTHON)
  # Debian's interpreter, the one with numpy (the first python3 on PATH may lack it).
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python for the module")
  find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
  if(NOT Python3_FOUND)
    message(FATAL_ERROR "biasreg's Python module needs python3-dev (apt-get install python3-dev), "
                        "or configure with -DBIASREG_BUILD_PYTHON=OFF.")
  endif()
  set(PYBIND11_FINDPYTHON ON)
  biasreg_require(pybind11 pybind11-dev CONFIG)
  # The libraries go into a shared module too.
  set_target_properties(biasreg_model biasreg_sim biasreg_estimators biasreg_app
                        PROPERTIES POSITION_INDEPENDENT_CODE ON)
  # Where `cmake --install` puts the module: the first of the prefix's
  # directories the interpreter reads (Debian: lib/python3/dist-packages for
  # /usr, lib/python3.X/dist-packages for /usr/local; a venv's prefix:
  # lib/python3.X/site-packages), else that last one, with PYTHONPATH to set.
  execute_process(
    COMMAND ${Python3_EXECUTABLE} -c
      "import os, sys; p = os.path.abspath(sys.argv[1]); v = 'python%d.%d' % sys.version_info[:2]; c = [os.path.join('lib', v, 'dist-packages'), os.path.join('lib', 'python3', 'dist-packages'), os.path.join('lib', v, 'site-packages')]; print(next((d for d in c if os.path.join(p, d) in sys.path), c[2]), end='')"
      ${CMAKE_INSTALL_PREFIX}
    OUTPUT_VARIABLE biasreg_python_dir RESULT_VARIABLE biasreg_python_status)
  if(NOT biasreg_python_status EQUAL 0)
    set(biasreg_python_dir lib/python3/dist-packages)
  endif()
  set(BIASREG_PYTHON_INSTALL_DIR ${biasreg_python_dir} CACHE STRING
      "Where cmake --install puts the Python module, relative to the prefix")
  add_subdirectory(python)
endif()

if(BIASREG_BUILD_TESTS)
  enable_testing()
  biasreg_require(GTest libgtest-dev)
  add_subdirectory(tests)
endif()
if(BIASREG_BUILD_BENCH)
  biasreg_require(benchmark libbenchmark-dev)
  add_subdirectory(bench)
endif()
if(BIASREG_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()

include(cmake/install.cmake)

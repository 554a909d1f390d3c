# A project of its own that uses the installed biasreg package:
#   cmake -S examples/cpp_consumer -B build-consumer -DCMAKE_PREFIX_PATH=PREFIX
#   cmake --build build-consumer && build-consumer/wnls_from_csv DATA.csv
cmake_minimum_required(VERSION 3.25)
project(biasreg_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(biasreg 0.1 CONFIG REQUIRED)
add_executable(wnls_from_csv wnls_from_csv.cpp)
target_link_libraries(wnls_from_csv PRIVATE biasreg::estimators)

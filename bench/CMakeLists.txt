add_executable(biasreg_benchmark biasreg_benchmark.cpp)
target_link_libraries(biasreg_benchmark PRIVATE biasreg::app benchmark::benchmark biasreg_flags)
target_compile_definitions(biasreg_benchmark PRIVATE BIASREG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# libFuzzer targets for every reader of user input (preset `fuzz`, run by
# scripts/fuzz.sh).  The libraries get coverage instrumentation through
# biasreg_flags (-fsanitize=fuzzer-no-link); these programs add libFuzzer's main.
foreach(target asterix observation_csv report_csv run_config sensors_config)
  add_executable(${target}_fuzz ${target}_fuzz.cpp)
  target_link_libraries(${target}_fuzz PRIVATE biasreg::app biasreg_flags)
  target_compile_options(${target}_fuzz PRIVATE -fsanitize=fuzzer)
  target_link_options(${target}_fuzz PRIVATE -fsanitize=fuzzer)
  list(APPEND biasreg_fuzz_targets ${target}_fuzz)
endforeach()
add_custom_target(fuzz DEPENDS ${biasreg_fuzz_targets})

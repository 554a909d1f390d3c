add_library(biasreg_sim coverage.cpp random_stream.cpp registration_world.cpp target_motion.cpp traffic.cpp trial_generator.cpp
                        vector_math.cpp)
add_library(biasreg::sim ALIAS biasreg_sim)
target_include_directories(biasreg_sim PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                            $<INSTALL_INTERFACE:include/biasreg>
                                            ${BIASREG_RANDOM123_INCLUDE})
target_link_libraries(biasreg_sim PUBLIC Eigen3::Eigen biasreg::model PRIVATE biasreg_flags)
# glibc's vector math library (libmvec, part of libc6-dev) on x86-64: the
# logarithms and sines of the draws four at a time (vector_math.hpp).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  find_library(BIASREG_LIBMVEC mvec)
endif()
if(BIASREG_LIBMVEC)
  target_compile_definitions(biasreg_sim PRIVATE BIASREG_HAVE_LIBMVEC=1)
  target_link_libraries(biasreg_sim PRIVATE mvec)
endif()
# SLEEF (libsleef-dev), where found: BIASREG_VECTOR_MATH=sleef, the same bits
# on every x86-64 processor (vector_math.hpp); its four-lane kernels alone are
# compiled for AVX and called only where the processor has it.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  find_path(BIASREG_SLEEF_INCLUDE sleef.h)
  find_library(BIASREG_SLEEF sleef)
endif()
if(BIASREG_SLEEF AND BIASREG_SLEEF_INCLUDE)
  target_sources(biasreg_sim PRIVATE vector_math_sleef_avx.cpp)
  set_source_files_properties(vector_math_sleef_avx.cpp PROPERTIES COMPILE_OPTIONS -mavx)
  target_include_directories(biasreg_sim PRIVATE ${BIASREG_SLEEF_INCLUDE})
  target_compile_definitions(biasreg_sim PRIVATE BIASREG_HAVE_SLEEF=1)
  target_link_libraries(biasreg_sim PRIVATE ${BIASREG_SLEEF})
endif()

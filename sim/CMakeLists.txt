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

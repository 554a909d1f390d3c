add_library(biasreg_sim registration_world.cpp target_motion.cpp trial_generator.cpp)
add_library(biasreg::sim ALIAS biasreg_sim)
target_include_directories(biasreg_sim PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                            $<INSTALL_INTERFACE:include/biasreg>
                                            ${BIASREG_RANDOM123_INCLUDE})
target_link_libraries(biasreg_sim PUBLIC Eigen3::Eigen biasreg::model PRIVATE biasreg_flags)

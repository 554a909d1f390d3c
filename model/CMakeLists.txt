add_library(biasreg_model earth.cpp earth_radar_model.cpp motion_model.cpp radar_model.cpp registration_setup.cpp replay_track.cpp
                          sensor_model.cpp)
add_library(biasreg::model ALIAS biasreg_model)
target_include_directories(biasreg_model PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                            $<INSTALL_INTERFACE:include>
                                            $<INSTALL_INTERFACE:include/biasreg>)
target_include_directories(biasreg_model SYSTEM PRIVATE ${BIASREG_GEOGRAPHICLIB_INCLUDE})
target_link_libraries(biasreg_model PUBLIC Eigen3::Eigen PRIVATE biasreg_flags
                                    ${BIASREG_GEOGRAPHICLIB})

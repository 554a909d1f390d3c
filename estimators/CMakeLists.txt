add_library(biasreg_estimators
  crlb.cpp
  ekf.cpp
  enum_names.cpp
  estimator_registry.cpp
  error_model.cpp
  exact_ml.cpp
  goodness_of_fit.cpp
  polar_regression.cpp
  polar_wls.cpp
  registration_bound.cpp
  registration_ekf.cpp
  registration_problem.cpp
  trajectory_ml.cpp
  taylor_ls.cpp
  wnls.cpp)
add_library(biasreg::estimators ALIAS biasreg_estimators)
target_include_directories(biasreg_estimators PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                            $<INSTALL_INTERFACE:include>
                                            $<INSTALL_INTERFACE:include/biasreg>)
target_link_libraries(biasreg_estimators PUBLIC Eigen3::Eigen biasreg::model PRIVATE biasreg_flags)
target_include_directories(biasreg_estimators SYSTEM PRIVATE ${BIASREG_BOOST_MATH_INCLUDE})

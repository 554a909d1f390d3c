# `cmake --install`: the libraries, their headers, the program, and a CMake
# package, so that another project can
#   find_package(biasreg CONFIG REQUIRED)
#   target_link_libraries(mine PRIVATE biasreg::estimators)
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set_target_properties(biasreg_model PROPERTIES EXPORT_NAME model)
set_target_properties(biasreg_sim PROPERTIES EXPORT_NAME sim)
set_target_properties(biasreg_estimators PROPERTIES EXPORT_NAME estimators)
set_target_properties(biasreg_app PROPERTIES EXPORT_NAME app)
set_target_properties(biasreg_flags PROPERTIES EXPORT_NAME flags)

install(TARGETS biasreg_flags biasreg_model biasreg_sim biasreg_estimators biasreg_app
        EXPORT biasregTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS biasreg RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
foreach(folder model sim estimators app)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${folder}/
          DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/biasreg/${folder}
          FILES_MATCHING PATTERN "*.hpp")
endforeach()

set(biasreg_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/biasreg)
install(EXPORT biasregTargets NAMESPACE biasreg:: DESTINATION ${biasreg_cmake_dir})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/biasregConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/biasregConfig.cmake
                              INSTALL_DESTINATION ${biasreg_cmake_dir})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/biasregConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
install(FILES ${PROJECT_BINARY_DIR}/biasregConfig.cmake
              ${PROJECT_BINARY_DIR}/biasregConfigVersion.cmake
        DESTINATION ${biasreg_cmake_dir})

include(GoogleTest)

# Every *_test.cpp below here is in the suite (a test of its own program,
# app/allocation_test.cpp, aside): a new test file needs no edit here.
file(GLOB_RECURSE biasreg_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
list(REMOVE_ITEM biasreg_test_sources ${CMAKE_CURRENT_SOURCE_DIR}/app/allocation_test.cpp)
add_executable(biasreg_tests ${biasreg_test_sources})
target_include_directories(biasreg_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
                                                 ${CMAKE_CURRENT_SOURCE_DIR}/estimators)
target_compile_definitions(biasreg_tests PRIVATE
  BIASREG_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  BIASREG_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  BIASREG_EXE="$<TARGET_FILE:biasreg>")
target_link_libraries(biasreg_tests PRIVATE biasreg::app GTest::gtest_main quadmath biasreg_flags)
add_dependencies(biasreg_tests biasreg)
gtest_discover_tests(biasreg_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# One test proves the per-trial loop allocates nothing: it replaces the global
# operator new, so it is a program of its own.
add_executable(biasreg_allocation_test app/allocation_test.cpp)
target_include_directories(biasreg_allocation_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(biasreg_allocation_test PRIVATE BIASREG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(biasreg_allocation_test PRIVATE biasreg::app GTest::gtest biasreg_flags)
gtest_discover_tests(biasreg_allocation_test DISCOVERY_TIMEOUT 60)

# The installed package, used from a project of its own (examples/cpp_consumer).
add_test(NAME Package.ConsumerFindsAndLinksTheInstalledPackage
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package/consumer_test.sh ${PROJECT_BINARY_DIR}
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(Package.ConsumerFindsAndLinksTheInstalledPackage PROPERTIES TIMEOUT 300)

# Scale-out: MPI processes and threads give the single process's bytes; a
# checkpointed run killed with SIGKILL resumes to the same bytes.
add_test(NAME Scale.MpiProcessesAndThreadsGiveTheSameOutputs
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scale/mpi_test.sh $<TARGET_FILE:biasreg>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/scale_mpi)
set_tests_properties(Scale.MpiProcessesAndThreadsGiveTheSameOutputs PROPERTIES
                     SKIP_RETURN_CODE 77 TIMEOUT 900)
add_test(NAME Scale.CheckpointKilledAndResumedEqualsUninterrupted
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scale/checkpoint_test.sh $<TARGET_FILE:biasreg>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/scale_checkpoint)
set_tests_properties(Scale.CheckpointKilledAndResumedEqualsUninterrupted PROPERTIES TIMEOUT 900)

# scripts/compare_outputs.py, the tolerance comparison of two output folders.
add_test(NAME Scripts.CompareOutputsReportsWhatDiffers
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scripts/compare_outputs_test.sh $<TARGET_FILE:biasreg>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/scripts_compare)
set_tests_properties(Scripts.CompareOutputsReportsWhatDiffers PROPERTIES TIMEOUT 300)

# report.html in headless Chromium: no console message, a screenshot that is
# not blank (skipped, saying why, where Chromium is absent).
add_test(NAME Report.OpensInChromiumWithoutConsoleErrors
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/report/browser_test.py
                 $<TARGET_FILE:biasreg> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/report)
set_tests_properties(Report.OpensInChromiumWithoutConsoleErrors PROPERTIES
                     SKIP_RETURN_CODE 77 TIMEOUT 300)

# plots/residual_map.py on `estimate --residuals` (DESIGN D6): a clean map, and
# one radar's azimuth error that the model lacks shown.
add_test(NAME Plots.ResidualMapShowsStructure
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scripts/residual_map_test.sh $<TARGET_FILE:biasreg>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/residual_map)
set_tests_properties(Plots.ResidualMapShowsStructure PROPERTIES TIMEOUT 300)

# plots/make_figures.py read through matplotlib's objects on small runs of each
# kind: axis labels with units, NEES on a linear axis with its band, every
# estimator its own line style and marker, legends in words.
add_test(NAME Plots.FiguresSayWhatTheyShow
         COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider
                 ${CMAKE_CURRENT_SOURCE_DIR}/python/test_figures.py)
set_tests_properties(Plots.FiguresSayWhatTheyShow PROPERTIES TIMEOUT 300
  ENVIRONMENT "BIASREG_PROGRAM=$<TARGET_FILE:biasreg>;BIASREG_SOURCE_DIR=${PROJECT_SOURCE_DIR}")

# An estimator that leaves out a form of its models does not compile.
get_target_property(biasreg_eigen_includes Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
list(GET biasreg_eigen_includes 0 biasreg_eigen_include)
add_test(NAME Registry.ForgottenFormIsACompileError
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/estimators/forms/forms_compile_test.sh
                 ${CMAKE_CXX_COMPILER} ${PROJECT_SOURCE_DIR} ${biasreg_eigen_include})
set_tests_properties(Registry.ForgottenFormIsACompileError PROPERTIES TIMEOUT 300)

# CONTRIBUTING's recipe on a copy of the sources: an estimator's file pair and
# its test, nothing else edited, are registered, in the suite and compile.
add_test(NAME Registry.AddingAnEstimatorIsOneFilePairAndOneTest
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/estimators/recipe/recipe_test.sh
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CXX_COMPILER} ${biasreg_eigen_include})
set_tests_properties(Registry.AddingAnEstimatorIsOneFilePairAndOneTest PROPERTIES TIMEOUT 300)

# Every relative link of the README and docs/ resolves; the README stays short.
add_test(NAME Docs.LinksResolve
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scripts/doc_links_test.py ${PROJECT_SOURCE_DIR})

# Every public header compiles on its own, included twice (its guard holds):
# one translation unit per header, built with the tests.
file(GLOB biasreg_public_headers RELATIVE ${PROJECT_SOURCE_DIR}
     ${PROJECT_SOURCE_DIR}/model/*.hpp ${PROJECT_SOURCE_DIR}/sim/*.hpp
     ${PROJECT_SOURCE_DIR}/estimators/*.hpp ${PROJECT_SOURCE_DIR}/app/*/*.hpp)
set(biasreg_header_units)
foreach(header ${biasreg_public_headers})
  string(MAKE_C_IDENTIFIER ${header} unit)
  set(file ${CMAKE_CURRENT_BINARY_DIR}/headers_alone/${unit}.cpp)
  file(CONFIGURE OUTPUT ${file} CONTENT "#include \"${header}\"\n#include \"${header}\"\n")
  list(APPEND biasreg_header_units ${file})
endforeach()
add_library(biasreg_headers_alone OBJECT ${biasreg_header_units})
target_link_libraries(biasreg_headers_alone PRIVATE biasreg::app biasreg_flags)

# The Python module (pytest), when it is built.
if(BIASREG_BUILD_PYTHON)
  add_test(NAME Python.pytest
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
                   --ignore=${CMAKE_CURRENT_SOURCE_DIR}/python/test_figures.py
                   ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(Python.pytest PROPERTIES TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;BIASREG_PROGRAM=$<TARGET_FILE:biasreg>;BIASREG_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  add_test(NAME Python.OwnEstimatorExample
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/own_estimator.py
                   --trials 20 --out ${CMAKE_CURRENT_BINARY_DIR}/own_estimator.png)
  set_tests_properties(Python.OwnEstimatorExample PROPERTIES TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python")
  # pip install of a clean copy into a fresh venv, offline (a full Release
  # build of the module: minutes; `ctest -LE package` leaves it out).  Not
  # in the sanitizer build, which would only repeat it.
  if(NOT BIASREG_SANITIZE)
    add_test(NAME Package.PipInstallsTheModuleOffline
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package/pip_install_test.sh ${PROJECT_SOURCE_DIR}
                     ${PROJECT_BINARY_DIR} ${CMAKE_CURRENT_BINARY_DIR}/pip_install)
    set_tests_properties(Package.PipInstallsTheModuleOffline PROPERTIES
                         LABELS package SKIP_RETURN_CODE 77 TIMEOUT 1200)
  endif()
  # examples/notebook.py, headless (matplotlib's Agg), its figure in the build tree.
  add_test(NAME Python.NotebookExample
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/notebook.py
                   ${CMAKE_CURRENT_BINARY_DIR}/notebook/notebook.png)
  set_tests_properties(Python.NotebookExample PROPERTIES TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python")
endif()

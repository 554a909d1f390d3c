# `import biasreg` (pybind11) for Debian's /usr/bin/python3: built into
# build/<preset>/python, installed by `cmake --install` into the prefix's
# site-packages directory for that interpreter (BIASREG_PYTHON_INSTALL_DIR,
# e.g. <prefix>/lib/python3/dist-packages, which Debian's python3 reads for
# /usr and /usr/local).  One file per command (commands.hpp), their shared
# pieces in support, the estimators written in Python in user_estimators.
pybind11_add_module(biasreg_python MODULE module.cpp support.cpp estimate.cpp simulate.cpp
                    run.cpp user_estimators.cpp)
set_target_properties(biasreg_python PROPERTIES OUTPUT_NAME biasreg
                      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# The docstrings, from the stub (the documentation's source).
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/generated/python/docstrings.hpp
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_CURRENT_BINARY_DIR}/generated/python
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/stub_docstrings.py
          ${CMAKE_CURRENT_SOURCE_DIR}/biasreg.pyi
          ${CMAKE_CURRENT_BINARY_DIR}/generated/python/docstrings.hpp
  DEPENDS biasreg.pyi stub_docstrings.py
  COMMENT "Docstrings from python/biasreg.pyi")
target_sources(biasreg_python PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated/python/docstrings.hpp)
target_include_directories(biasreg_python PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(biasreg_python PRIVATE biasreg::app)
configure_file(biasreg.pyi ${CMAKE_CURRENT_BINARY_DIR}/biasreg.pyi COPYONLY)
install(TARGETS biasreg_python LIBRARY DESTINATION ${BIASREG_PYTHON_INSTALL_DIR})
install(FILES biasreg.pyi DESTINATION ${BIASREG_PYTHON_INSTALL_DIR})

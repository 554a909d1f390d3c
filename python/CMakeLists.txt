# `import biasreg` (pybind11) for Debian's /usr/bin/python3: built into
# build/<preset>/python, installed by `cmake --install` into
# <prefix>/lib/python3/dist-packages (on Debian's path for /usr and /usr/local).
# One file per command (commands.hpp), their shared pieces in support.
pybind11_add_module(biasreg_python MODULE module.cpp support.cpp estimate.cpp simulate.cpp
                    run.cpp)
set_target_properties(biasreg_python PROPERTIES OUTPUT_NAME biasreg
                      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(biasreg_python PRIVATE biasreg::app)
configure_file(biasreg.pyi ${CMAKE_CURRENT_BINARY_DIR}/biasreg.pyi COPYONLY)
install(TARGETS biasreg_python LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/python3/dist-packages)
install(FILES biasreg.pyi DESTINATION ${CMAKE_INSTALL_LIBDIR}/python3/dist-packages)

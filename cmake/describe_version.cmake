# Run at build time (cmake -P): writes OUT, the build's description from
# `git describe` of SOURCE_DIR ("v0.1.0-12-gabc1234-dirty" or a bare commit),
# or FALLBACK where the sources are not a git checkout (an unpacked sdist).
# OUT is rewritten only when its text changes, so an unchanged checkout
# rebuilds nothing.
execute_process(COMMAND git -C "${SOURCE_DIR}" describe --tags --always --dirty
                OUTPUT_VARIABLE described OUTPUT_STRIP_TRAILING_WHITESPACE
                RESULT_VARIABLE failed ERROR_QUIET)
if(failed OR described STREQUAL "")
  set(described "${FALLBACK}")
endif()
set(text "// Written by cmake/describe_version.cmake at build time.\n")
string(APPEND text "namespace biasreg::app {\n")
string(APPEND text "const char* program_build() { return \"${described}\"; }\n")
string(APPEND text "}  // namespace biasreg::app\n")
if(EXISTS "${OUT}")
  file(READ "${OUT}" previous)
else()
  set(previous "")
endif()
if(NOT previous STREQUAL text)
  file(WRITE "${OUT}" "${text}")
endif()

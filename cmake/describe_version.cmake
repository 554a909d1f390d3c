# Run at build time (cmake -P): writes OUT, the build's description from
# `git describe` of SOURCE_DIR ("v0.1.0-12-gabc1234-dirty" or a bare commit),
# or FALLBACK where the sources are not a git checkout of their own (a copy).
# OUT is rewritten only when its text changes, so an unchanged checkout
# rebuilds nothing.
# Only SOURCE_DIR's own checkout: sources unpacked inside another one (a
# copy under a build folder) must not take that one's commit.
execute_process(COMMAND git -C "${SOURCE_DIR}" rev-parse --show-toplevel
                OUTPUT_VARIABLE top OUTPUT_STRIP_TRAILING_WHITESPACE
                RESULT_VARIABLE failed ERROR_QUIET)
set(described "")
if(NOT failed)
  file(REAL_PATH "${SOURCE_DIR}" source_real)
  file(REAL_PATH "${top}" top_real)
  if(source_real STREQUAL top_real)
    execute_process(COMMAND git -C "${SOURCE_DIR}" describe --tags --always --dirty
                    OUTPUT_VARIABLE described OUTPUT_STRIP_TRAILING_WHITESPACE
                    RESULT_VARIABLE failed ERROR_QUIET)
  endif()
endif()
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

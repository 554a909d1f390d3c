// toml++'s implementation, compiled once here (TOML_HEADER_ONLY=0 everywhere
// else), so that the program needs no libtomlplusplus at run time.  Built as
// Debian builds the library, without toml++'s internal assertions, in every
// build type; the inputs its parser asserts on (control characters) are
// refused before it sees them (toml_reader.hpp).
#ifndef NDEBUG
#define NDEBUG
#endif
#define TOML_IMPLEMENTATION
#include <toml++/toml.h>

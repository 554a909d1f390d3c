// toml++'s implementation, compiled once here (TOML_HEADER_ONLY=0 everywhere
// else), so that the program needs no libtomlplusplus at run time.
#define TOML_IMPLEMENTATION
#include <toml++/toml.h>

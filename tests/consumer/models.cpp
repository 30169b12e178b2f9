// The named compositions compiled once for the program (main.cpp declares them with
// R4D_EXTERN_MODELS): the pattern of docs/estimator.md, "Compile time".
#include <r4d/models/instantiate.hpp>

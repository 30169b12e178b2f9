#pragma once
// The named compositions' members, compiled here, for a program whose other units define
// R4D_EXTERN_MODELS (models.hpp, "compiled once"). Include it in exactly one unit of the
// program, compiled with the same flags as the others.
#include "r4d/models.hpp"

namespace r4d {
R4D_GEOMETRY_MODELS(R4D_MODELS_DEFINE)
R4D_IMAGE_MODELS(R4D_MODELS_DEFINE)
}  // namespace r4d

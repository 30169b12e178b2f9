#pragma once
// r4d's version, for code that builds against more than one (CMake's project version; the top
// CMakeLists.txt refuses to configure when the two differ). `r4d --version` prints it too.
#define R4D_VERSION_MAJOR 0
#define R4D_VERSION_MINOR 1
#define R4D_VERSION_PATCH 0
#define R4D_VERSION_STRING "0.1.0"
// One number that grows with each release: 10000 major + 100 minor + patch.
#define R4D_VERSION_NUMBER (R4D_VERSION_MAJOR * 10000 + R4D_VERSION_MINOR * 100 + R4D_VERSION_PATCH)

# The Python module `r4d` (pybind11): r4d/_r4d*.so beside r4d/__init__.py in the build tree's
# python/ folder, installed to <prefix>/lib/python3/dist-packages/r4d (Debian's layout: the
# installed prefix's share/r4d/models is found from there). Built where Python 3's headers and
# pybind11 are (Debian's python3-dev and pybind11-dev), for Debian's /usr/bin/python3 by default:
# numpy and pytest are its packages.
set(R4D_PYTHON AUTO CACHE STRING "The Python module (pybind11): AUTO (when found), ON, OFF")
set_property(CACHE R4D_PYTHON PROPERTY STRINGS AUTO ON OFF)
if(R4D_PYTHON STREQUAL "OFF")
    return()
endif()
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python 3 COMPONENTS Interpreter Development.Module)
set(PYBIND11_FINDPYTHON ON)
if(Python_FOUND)
    find_package(pybind11 2.6 CONFIG QUIET)
endif()
if(NOT Python_FOUND OR NOT pybind11_FOUND)
    if(R4D_PYTHON STREQUAL "ON")
        message(FATAL_ERROR "r4d: R4D_PYTHON=ON needs Python 3's headers and pybind11 (python3-dev, pybind11-dev)")
    endif()
    message(STATUS "r4d: the Python module is off (it needs python3-dev and pybind11-dev)")
    return()
endif()
message(STATUS "r4d: the Python module for ${Python_EXECUTABLE} (pybind11 ${pybind11_VERSION})")

set(R4D_PYTHON_DIR "lib/python3/dist-packages" CACHE STRING "Where the r4d package installs, under the prefix")
# NO_EXTRAS: no link-time optimisation (it tripled the module's build on 2 cores for no measured gain).
pybind11_add_module(r4d_python MODULE NO_EXTRAS r4d_python.cpp)
set_target_properties(r4d_python PROPERTIES OUTPUT_NAME _r4d CXX_VISIBILITY_PRESET hidden LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/r4d)
target_include_directories(r4d_python PRIVATE ${PROJECT_SOURCE_DIR}/apps)  # common/figures.hpp
target_link_libraries(r4d_python PRIVATE r4d r4d_sim r4d_build_flags)  # r4d_sim: Cairo, for the pictures
target_compile_definitions(r4d_python PRIVATE R4D_SOURCE_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
configure_file(r4d/__init__.py ${CMAKE_CURRENT_BINARY_DIR}/r4d/__init__.py COPYONLY)
install(TARGETS r4d_python LIBRARY DESTINATION ${R4D_PYTHON_DIR}/r4d)
install(FILES r4d/__init__.py DESTINATION ${R4D_PYTHON_DIR}/r4d)

# pytest on the module (Debian's python3-pytest), with the `r4d` command for the parity checks and
# r4d-sim for a tracking root.
if(R4D_BUILD_TESTS AND TARGET r4d_cli AND TARGET r4d-sim)
    add_test(NAME python_bindings
             COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    set_tests_properties(python_bindings PROPERTIES LABELS python
        ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};R4D_CLI=$<TARGET_FILE:r4d_cli>;R4D_SIM=$<TARGET_FILE:r4d-sim>;R4D_SOURCE_DIR=${PROJECT_SOURCE_DIR};R4D_TEST_WORK=${CMAKE_CURRENT_BINARY_DIR}/test_work")
endif()

# cmake -DBUILD_DIR=... -DEXAMPLES_DIR=... -DWORK_DIR=... -DCXX_COMPILER=... -DEXAMPLES=a,b -P from_install.cmake
# Installs r4d's build tree into WORK_DIR/prefix, configures examples/ as a project of its own
# against that prefix alone (find_package(r4d)), builds it and runs every example.
foreach(var BUILD_DIR EXAMPLES_DIR WORK_DIR CXX_COMPILER EXAMPLES)
    if(NOT DEFINED ${var})
        message(FATAL_ERROR "from_install.cmake: -D${var}=... is required")
    endif()
endforeach()
string(REPLACE "," ";" EXAMPLES "${EXAMPLES}")
set(prefix ${WORK_DIR}/prefix)
set(build ${WORK_DIR}/build)
file(REMOVE_RECURSE ${WORK_DIR})

function(step what)
    message(STATUS "examples from install: ${what}")
    execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc)
    if(NOT rc EQUAL 0)
        message(FATAL_ERROR "examples from install: ${what} failed (${rc})")
    endif()
endfunction()

step("install into ${prefix}" ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix})
step("configure ${EXAMPLES_DIR}" ${CMAKE_COMMAND} -S ${EXAMPLES_DIR} -B ${build} -DCMAKE_BUILD_TYPE=Release
     -DCMAKE_CXX_COMPILER=${CXX_COMPILER} -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF)
step("build" ${CMAKE_COMMAND} --build ${build} -j 2)
foreach(example ${EXAMPLES})
    step("run ${example}" ${build}/${example} ${WORK_DIR}/run/${example})
endforeach()
list(JOIN EXAMPLES ", " names)
message(STATUS "examples from install: ${names} built against ${prefix} alone, and ran")

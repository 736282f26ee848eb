# The tiny runtime around generated/<robot>/: libraries, an example loop, a CSV replay tool and
# the C tests. Configure with -DROBOT=<name> (default ets_marse).
cmake_minimum_required(VERSION 3.16)
project(smc_runtime C CXX)

set(ROBOT "ets_marse" CACHE STRING "robot folder under generated/")
set(GENERATED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../generated/${ROBOT}" CACHE PATH "generated code")
option(SMC_SANITIZE "also build the ASan+UBSan test" ON)
option(SMC_EIGEN "also build the Eigen C++ test" ON)
string(TOUPPER "${ROBOT}" ROBOT_UPPER)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_C_FLAGS_RELEASE "-O2")
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

if(NOT EXISTS "${GENERATED_DIR}/CMakeLists.txt")
  message(FATAL_ERROR "no generated code in ${GENERATED_DIR}: run smcgen generate first")
endif()
# The generated folder's own CMakeLists (what an integrator adds too) lists its sources.
add_subdirectory("${GENERATED_DIR}" "${CMAKE_BINARY_DIR}/generated" EXCLUDE_FROM_ALL)
set(ROBOT_SOURCES ${${ROBOT_UPPER}_SOURCES})
set(ROBOT_HAS_CONTROLLER ${${ROBOT_UPPER}_HAS_CONTROLLER})
set(STRICT -std=c99 -Wall -Wextra -Wpedantic -Werror)
set(ROBOT_DEFS SMC_ROBOT=${ROBOT} SMC_ROBOT_UPPER=${ROBOT_UPPER} SMC_HEADER="${ROBOT}.h")

function(smc_library name kind)
  add_library(${name} ${kind} ${ROBOT_SOURCES})
  target_include_directories(${name} PUBLIC "${GENERATED_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/include")
  target_compile_options(${name} PRIVATE ${STRICT} ${ARGN})
  target_compile_definitions(${name} PUBLIC ${ROBOT_DEFS})
  target_link_libraries(${name} PUBLIC m)
endfunction()

smc_library(smc_${ROBOT} STATIC)
smc_library(smc_${ROBOT}_shared SHARED)
smc_library(smc_${ROBOT}_float_shared SHARED -Wdouble-promotion)
target_compile_definitions(smc_${ROBOT}_float_shared PUBLIC SMC_USE_FLOAT)
smc_library(smc_${ROBOT}_float STATIC -Wdouble-promotion)
target_compile_definitions(smc_${ROBOT}_float PUBLIC SMC_USE_FLOAT)

enable_testing()
# A dynamics-only robot (no [controller]) gets its libraries and the compile checks below only.
if(ROBOT_HAS_CONTROLLER)
function(smc_program name source lib)
  add_executable(${name} ${source})
  target_compile_options(${name} PRIVATE ${STRICT})
  target_link_libraries(${name} PRIVATE ${lib})
endfunction()

smc_program(control_loop examples/control_loop.c smc_${ROBOT})
smc_program(smc_replay src/smc_replay.c smc_${ROBOT})
smc_program(test_api tests/test_api.c smc_${ROBOT})

smc_program(test_api_float tests/test_api.c smc_${ROBOT}_float)
target_compile_options(test_api_float PRIVATE -Wdouble-promotion)

# -Ofast / -ffast-math, common on Cortex-M: the NaN checks must survive it.
smc_library(smc_${ROBOT}_fastmath STATIC -Ofast)
smc_program(test_api_fastmath tests/test_api.c smc_${ROBOT}_fastmath)
target_compile_options(test_api_fastmath PRIVATE -Ofast)

# White-box tests of the law's helpers: the test includes the generated controller source.
function(smc_helpers_test name lib)
  add_executable(${name} tests/test_law_helpers.c)
  target_compile_options(${name} PRIVATE ${STRICT} ${ARGN})
  target_compile_definitions(${name} PRIVATE SMC_CONTROLLER_SOURCE="${ROBOT}_controller.c")
  target_link_libraries(${name} PRIVATE ${lib})
endfunction()
smc_helpers_test(test_law_helpers smc_${ROBOT})
smc_helpers_test(test_law_helpers_float smc_${ROBOT}_float)
smc_helpers_test(test_law_helpers_fastmath smc_${ROBOT}_fastmath -Ofast)

add_test(NAME api COMMAND test_api)
add_test(NAME api_float COMMAND test_api_float)
add_test(NAME api_fastmath COMMAND test_api_fastmath)
# A step in a signal handler preempting set_gains (POSIX timers: the host's stand-in for an ISR).
if(UNIX)
  smc_program(test_preempt tests/test_preempt.c smc_${ROBOT})
  smc_program(test_preempt_float tests/test_preempt.c smc_${ROBOT}_float)
  add_test(NAME preempt COMMAND test_preempt)
  add_test(NAME preempt_float COMMAND test_preempt_float)
endif()
add_test(NAME law_helpers COMMAND test_law_helpers)
add_test(NAME law_helpers_float COMMAND test_law_helpers_float)
add_test(NAME law_helpers_fastmath COMMAND test_law_helpers_fastmath)
add_test(NAME example_loop COMMAND control_loop 2000)

if(SMC_SANITIZE)
  set(SAN -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_library(smc_${ROBOT}_san STATIC ${ROBOT_SOURCES})
  target_include_directories(smc_${ROBOT}_san PUBLIC "${GENERATED_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/include")
  target_compile_options(smc_${ROBOT}_san PRIVATE ${STRICT} ${SAN} -O1)
  target_compile_definitions(smc_${ROBOT}_san PUBLIC ${ROBOT_DEFS})
  target_link_libraries(smc_${ROBOT}_san PUBLIC m)
  add_executable(test_api_san tests/test_api.c)
  target_compile_options(test_api_san PRIVATE ${STRICT} ${SAN} -O1)
  target_link_options(test_api_san PRIVATE ${SAN})
  target_link_libraries(test_api_san PRIVATE smc_${ROBOT}_san)
  add_test(NAME api_asan_ubsan COMMAND test_api_san)
endif()
endif()  # ROBOT_HAS_CONTROLLER

if(SMC_EIGEN AND ROBOT_HAS_CONTROLLER)
  find_path(EIGEN_INCLUDE Eigen/Core PATHS /usr/include/eigen3 ${EIGEN_ROOT} PATH_SUFFIXES eigen3)
  if(NOT EIGEN_INCLUDE)
    message(FATAL_ERROR "Eigen not found (apt-get install libeigen3-dev, or -DEIGEN_ROOT=...)")
  endif()
  add_executable(test_eigen tests/test_eigen.cpp)
  target_include_directories(test_eigen PRIVATE "${EIGEN_INCLUDE}")
  target_compile_options(test_eigen PRIVATE -std=c++17 -Wall -Wextra -Wpedantic -Werror)
  target_link_libraries(test_eigen PRIVATE smc_${ROBOT})
  add_test(NAME eigen_llt COMMAND test_eigen)
endif()

# The generated C must also compile as C++, and warning-free with clang.
add_test(NAME compiles_as_cxx COMMAND ${CMAKE_CXX_COMPILER} -x c++ -std=c++17 -Wall -Wextra
         -Wpedantic -Werror -fsyntax-only -I${GENERATED_DIR} ${ROBOT_SOURCES})
find_program(CLANG clang)
if(CLANG)
  add_test(NAME compiles_with_clang COMMAND ${CLANG} -std=c99 -Wall -Wextra -Wpedantic -Werror
           -fsyntax-only -I${GENERATED_DIR} ${ROBOT_SOURCES})
  add_test(NAME compiles_with_clang_float COMMAND ${CLANG} -DSMC_USE_FLOAT -std=c99 -Wall -Wextra
           -Wpedantic -Wdouble-promotion -Werror -fsyntax-only -I${GENERATED_DIR} ${ROBOT_SOURCES})
endif()

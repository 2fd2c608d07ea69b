cmake_minimum_required(VERSION 3.20)
project(vloc VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# GeographicLib ships its Find module here on Debian, not a CMake config.
list(APPEND CMAKE_MODULE_PATH /usr/share/cmake/geographiclib)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d dnn)
find_package(OpenImageIO REQUIRED)
find_package(GeographicLib REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(GTest REQUIRED)
find_package(OpenMP REQUIRED)  # FAISS links OpenMP::OpenMP_CXX
find_package(faiss REQUIRED)
find_package(Ceres REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(flann CONFIG REQUIRED)  # target flann::flann_cpp
find_library(XXHASH_LIBRARY NAMES xxhash REQUIRED)
find_path(XXHASH_INCLUDE_DIR xxhash.h REQUIRED)

# Version and commit baked into provenance sidecars.
execute_process(COMMAND git rev-parse --short=12 HEAD
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR} OUTPUT_VARIABLE VLOC_GIT_COMMIT
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT VLOC_GIT_COMMIT)
  set(VLOC_GIT_COMMIT "unknown")
endif()

enable_testing()
include(GoogleTest)

# vloc_library(NAME SOURCES ... DEPS ...): one common/ domain as a target.
function(vloc_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS})
endfunction()

# vloc_test(NAME SOURCES ... DEPS ...): a gtest binary registered with CTest.
function(vloc_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    VLOC_SOURCE_DIR="${CMAKE_SOURCE_DIR}" VLOC_BINARY_DIR="${CMAKE_BINARY_DIR}")
  set(labels unit ${ARG_LABELS})
  gtest_discover_tests(${name} PROPERTIES LABELS "${labels}" DISCOVERY_TIMEOUT 60)
endfunction()

# vloc_stage(NAME LIB MAIN): a thin stage binary vloc-NAME.
function(vloc_stage name lib main)
  add_executable(vloc-${name} ${main})
  target_link_libraries(vloc-${name} PRIVATE ${lib})
  install(TARGETS vloc-${name} RUNTIME DESTINATION bin)
endfunction()

# A fuzzing build (clang): instrument every vloc source for libFuzzer and AddressSanitizer.
option(VLOC_FUZZ "build the libFuzzer targets of tests/fuzz (clang only)" OFF)
if(VLOC_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "VLOC_FUZZ needs clang: CC=clang CXX=clang++ cmake -DVLOC_FUZZ=ON ...")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address)
endif()

add_subdirectory(common)
if(VLOC_FUZZ)  # the fuzz build needs the readers only
  add_subdirectory(tests/fuzz)
  return()
endif()
add_subdirectory(stages)
add_subdirectory(tests)
add_subdirectory(bench/image)
add_subdirectory(bench/localize)
add_subdirectory(bench/matching)
add_subdirectory(bench/render)
add_subdirectory(bench/retrieval)
add_subdirectory(bench/georegister)

# Formatting: `cmake --build build --target format` rewrites, `format-check` fails on drift.
file(GLOB_RECURSE VLOC_FORMAT_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_SOURCE_DIR}/common/*.h ${CMAKE_SOURCE_DIR}/common/*.cc
  ${CMAKE_SOURCE_DIR}/stages/*.h ${CMAKE_SOURCE_DIR}/stages/*.cc
  ${CMAKE_SOURCE_DIR}/tests/*.h ${CMAKE_SOURCE_DIR}/tests/*.cc
  ${CMAKE_SOURCE_DIR}/bench/*.h ${CMAKE_SOURCE_DIR}/bench/*.cc)
find_program(CLANG_FORMAT NAMES clang-format clang-format-14)
if(CLANG_FORMAT)
  add_custom_target(format COMMAND ${CLANG_FORMAT} -i ${VLOC_FORMAT_SOURCES}
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  add_custom_target(format-check
    COMMAND ${CLANG_FORMAT} --dry-run --Werror ${VLOC_FORMAT_SOURCES}
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
endif()

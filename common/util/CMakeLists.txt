configure_file(version.h.in ${CMAKE_BINARY_DIR}/generated/common/util/version.h @ONLY)
vloc_library(vloc_util
  SOURCES atomic_file.cc checksum.cc cli.cc error.cc logging.cc progress.cc resources.cc workspace.cc
          random.cc shard.cc signals.cc text.cc
  DEPS CLI11::CLI11 nlohmann_json::nlohmann_json ${XXHASH_LIBRARY})
target_include_directories(vloc_util PUBLIC ${CMAKE_BINARY_DIR}/generated)
target_include_directories(vloc_util PRIVATE ${XXHASH_INCLUDE_DIR})
vloc_test(vloc_util_test
  SOURCES atomic_file_test.cc random_test.cc shard_test.cc text_test.cc progress_test.cc cli_test.cc
    parallel_test.cc
  DEPS vloc_util)

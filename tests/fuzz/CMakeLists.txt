# libFuzzer targets of the artifact readers (docs/RELIABILITY.md, "Fuzzing"). Built only in a
# clang build configured with -DVLOC_FUZZ=ON (`make -f Makefile.eval fuzz` does it in
# build-fuzz/), where every vloc source is compiled with -fsanitize=fuzzer-no-link,address.
set(VLOC_FUZZ_TARGETS text_artifacts kapture features_h5 preset)
foreach(t ${VLOC_FUZZ_TARGETS})
  add_executable(vloc-fuzz-${t} fuzz_${t}.cc)
  target_link_libraries(vloc-fuzz-${t} PRIVATE vloc_io)
  target_link_options(vloc-fuzz-${t} PRIVATE -fsanitize=fuzzer)
  list(APPEND VLOC_FUZZ_BINARIES vloc-fuzz-${t})
endforeach()
add_executable(vloc-fuzz-seeds fuzz_seeds.cc)
target_link_libraries(vloc-fuzz-seeds PRIVATE vloc_io)
add_custom_target(vloc_fuzz DEPENDS ${VLOC_FUZZ_BINARIES} vloc-fuzz-seeds)

# libFuzzer targets (docs/fuzzing.md): configure with clang and GRIN_FUZZ=ON (scripts/fuzz).
foreach(target scene mesh vdb)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE grin_core)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()

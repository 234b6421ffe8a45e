# One libFuzzer target per input that comes from outside (docs/fuzzing.md). Each asserts the
# property that matters, not only that nothing crashes. With TOILE_FUZZ they link libFuzzer
# (make fuzz); otherwise a replay driver runs every input of corpus/<target>/ once, in CTest, so
# each crash found and fixed stays a regression test.
set(TOILE_FUZZ_TARGETS http journal images manifest lp config dlpc350 frames modbus)

add_custom_target(fuzz_all)
if(NOT TOILE_FUZZ)
  add_library(toile_fuzz_replay OBJECT replay_main.cc)
  toile_warnings(toile_fuzz_replay)
endif()
foreach(name IN LISTS TOILE_FUZZ_TARGETS)
  set(target fuzz_${name})
  add_dependencies(fuzz_all ${target})
  if(TOILE_FUZZ)
    add_executable(${target} ${name}_fuzz.cc)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${target} ${name}_fuzz.cc $<TARGET_OBJECTS:toile_fuzz_replay>)
  endif()
  target_link_libraries(${target} PRIVATE toile::daemon opencv_imgproc)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/drivers/src)
  target_compile_definitions(${target} PRIVATE TOILE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  toile_warnings(${target})
  add_test(NAME fuzz/${name} COMMAND ${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set_tests_properties(fuzz/${name} PROPERTIES TIMEOUT 300 LABELS fuzz)
endforeach()

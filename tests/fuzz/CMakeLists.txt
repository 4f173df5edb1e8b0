# Fuzz harnesses, one per parser: scene, case and study files, and the checkpoint reader. With
# GRANSHEAR_FUZZ (preset `fuzz`, clang) each is a libFuzzer executable, fuzz_<name>, that
# scripts/fuzz.sh runs; otherwise, with the tests, each is linked with replay_main.cpp into
# fuzz_replay_<name>, and the suite replays its corpus (corpus/<name>/: the seeds, and every input
# a fuzz run found interesting enough to keep) through the normal build.
set(GRANSHEAR_FUZZ_HARNESSES scene case study checkpoint)
foreach(name ${GRANSHEAR_FUZZ_HARNESSES})
  if(GRANSHEAR_FUZZ)
    add_executable(fuzz_${name} fuzz_${name}.cpp)
    target_link_libraries(fuzz_${name} PRIVATE granshear_core granshear_warnings)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
  elseif(GRANSHEAR_BUILD_TESTS)
    add_executable(fuzz_replay_${name} fuzz_${name}.cpp replay_main.cpp)
    target_link_libraries(fuzz_replay_${name} PRIVATE granshear_core granshear_warnings)
    add_test(NAME fuzz.replay_${name} COMMAND fuzz_replay_${name}
                                              ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(fuzz.replay_${name} PROPERTIES LABELS unit TIMEOUT 600
                                                        FIXTURES_REQUIRED hermetic)
  endif()
endforeach()

# Every tests/test_<name>.cpp is a GoogleTest binary; its ctest label (tier) is `unit` unless
# listed here. Tiers: unit (fast tests of one piece: the whole tier well under a minute, `ctest -L
# unit`), physics (exact reference cases), regression (determinism, resume, whole cases, and every
# command-line script: each runs the program end to end). The default suite runs all three.
include(GoogleTest)
set(GRANSHEAR_TEST_TIERS test_physics=physics test_determinism=regression test_direct_shear=regression
    test_constant_volume=regression
    test_critical_state=regression
    test_cyclic=regression
    test_multi_stage=regression
    test_protocol=regression
    test_densities=regression
    test_stages=regression)
file(GLOB GRANSHEAR_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${GRANSHEAR_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  set(label unit)
  foreach(entry ${GRANSHEAR_TEST_TIERS})
    if(entry MATCHES "^${name}=(.*)$")
      set(label ${CMAKE_MATCH_1})
    endif()
  endforeach()
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE granshear_core GTest::gtest_main granshear_warnings)
  target_compile_definitions(${name} PRIVATE GRANSHEAR_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                                             GRANSHEAR_DEM_EXE="$<TARGET_FILE:dem>")
  add_dependencies(${name} dem)
  # Passive OpenMP waiting: the determinism test runs more threads than this machine has cores,
  # and spinning threads would then wait for each other's time slices.
  gtest_discover_tests(${name} PROPERTIES LABELS ${label} ENVIRONMENT OMP_WAIT_POLICY=PASSIVE
                       FIXTURES_REQUIRED hermetic DISCOVERY_TIMEOUT 60)
endforeach()

# Command-line tests (shell scripts driving build/dem), one ctest each. The bound is generous:
# on a loaded 2-core machine the figures test (a whole quick study) has taken over 300 s.
# Under the sanitizers the program runs two to three times slower: three times the bound.
set(GRANSHEAR_CLI_TIMEOUT 900)
if(GRANSHEAR_SANITIZE)
  set(GRANSHEAR_CLI_TIMEOUT 2700)
endif()
file(GLOB GRANSHEAR_CLI_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_*.sh)
foreach(script ${GRANSHEAR_CLI_TESTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME cli.${name} COMMAND bash ${script} $<TARGET_FILE:dem> ${CMAKE_SOURCE_DIR})
  set_tests_properties(cli.${name} PROPERTIES LABELS regression TIMEOUT ${GRANSHEAR_CLI_TIMEOUT}
                                              FIXTURES_REQUIRED hermetic)
endforeach()

# The Python scripts' unit tests (pytest, Debian's python3-pytest; synthetic results folders).
add_test(NAME python.scripts COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider
                                     ${CMAKE_CURRENT_SOURCE_DIR}/python)
set_tests_properties(python.scripts PROPERTIES LABELS unit TIMEOUT 300)

# The Slurm job array against a real single-node Slurm of the script's own (its daemons,
# configuration, munge key and socket in a temporary folder, beside any Slurm of the machine).
add_test(NAME slurm.job_array COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/slurm_test.sh $<TARGET_FILE:dem>)
set_tests_properties(slurm.job_array PROPERTIES LABELS regression TIMEOUT 900 RUN_SERIAL TRUE
                                                FIXTURES_REQUIRED hermetic)

# The suite must leave the machine's Slurm and munge alone: before every other test, the
# configuration and daemons are recorded and three sentinel processes named slurmctld, slurmd and
# munged are started; after all of them, the state must be the same and the sentinels alive.
set(GRANSHEAR_HERMETIC_DIR ${CMAKE_BINARY_DIR}/hermetic)
add_test(NAME hermetic.record COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/hermetic/sentinel_start.sh
                                      ${GRANSHEAR_HERMETIC_DIR})
add_test(NAME hermetic.unchanged COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/hermetic/sentinel_check.sh
                                         ${GRANSHEAR_HERMETIC_DIR})
set_tests_properties(hermetic.record PROPERTIES LABELS unit FIXTURES_SETUP hermetic TIMEOUT 60)
set_tests_properties(hermetic.unchanged PROPERTIES LABELS unit FIXTURES_CLEANUP hermetic TIMEOUT 60)

# Fault-injection suite (docs/testing.md, the fault suite): the scenarios of the issue with real armpc-service,
# armpc-plant (its fault injector) and armpc-supervisor processes over loopback DDS, the
# configuration-error exits, and the injector itself. Domains 100..149, one per executable.
# Run them alone with: ctest --test-dir build -L fault

add_executable(fault_test_injector test_fault_injector.cpp)
target_link_libraries(fault_test_injector PRIVATE armpc_plant_faults GTest::gtest_main)
armpc_target_defaults(fault_test_injector)
gtest_add_tests(TARGET fault_test_injector SOURCES test_fault_injector.cpp TEST_LIST injector_tests)

set(domain 101)
foreach(name supervisor_policy config_errors scenarios_samples scenarios_gaps scenarios_supervision)
  armpc_add_dds_test(fault_${name} DOMAIN ${domain} SOURCES test_${name}.cpp LIBRARIES armpc_runtime)
  target_include_directories(fault_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
    ${CMAKE_CURRENT_SOURCE_DIR}/../integration/runtime)
  target_compile_definitions(fault_${name} PRIVATE ARMPC_SERVICE_EXE="$<TARGET_FILE:armpc-service>"
    ARMPC_PLANT_EXE="$<TARGET_FILE:armpc-plant>" ARMPC_SUPERVISOR_EXE="$<TARGET_FILE:armpc-supervisor>")
  add_dependencies(fault_${name} armpc-service armpc-plant armpc-supervisor)
  math(EXPR domain "${domain} + 1")
endforeach()
# Every test of this folder carries the fault label (the DDS ones also integration;dds).
get_property(fault_tests DIRECTORY PROPERTY TESTS)
set_tests_properties(${fault_tests} PROPERTIES LABELS "integration;dds;fault")
set_tests_properties(${injector_tests} PROPERTIES LABELS "fault")

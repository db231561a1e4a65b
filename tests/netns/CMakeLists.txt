# The multi-host test: network namespaces as hosts (tests/netns/multihost.sh). It needs root and
# `ip netns`; without them it exits 77 and ctest reports it as skipped, with the reason.
# Its DDS traffic stays inside the namespaces it creates (198.51.100.0/24 on a bridge in its own
# "switch" namespace), so its domain cannot meet the loopback tests'; 195 keeps it apart anyway.
add_executable(armpc_wire_recorder wire_recorder.cpp)
target_link_libraries(armpc_wire_recorder PRIVATE armpc_dds CLI11::CLI11)
armpc_target_defaults(armpc_wire_recorder)

add_test(NAME netns_multihost COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/multihost.sh)
set_tests_properties(netns_multihost PROPERTIES
  ENVIRONMENT "ARMPC_BUILD_DIR=${PROJECT_BINARY_DIR};ARMPC_DDS_DOMAIN=195;ARMPC_RECORDER_EXE=$<TARGET_FILE:armpc_wire_recorder>"
  SKIP_RETURN_CODE 77
  TIMEOUT 300
  LABELS "integration;netns")

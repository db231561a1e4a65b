# A discovery tag unique to this build tree (the <Tag> of loopback.xml and secure.xml): two
# checkouts testing at once share domain ids but never discover each other's participants.
string(MD5 ARMPC_TEST_DDS_TAG "${PROJECT_BINARY_DIR}")
string(SUBSTRING "${ARMPC_TEST_DDS_TAG}" 0 12 ARMPC_TEST_DDS_TAG)
set(ARMPC_TEST_DDS_TAG "armpc-test-${ARMPC_TEST_DDS_TAG}")
# Every tests/unit/**/test_*.cpp becomes one gtest executable, discovered by ctest.
file(GLOB_RECURSE ARMPC_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_*.cpp)
foreach(src ${ARMPC_UNIT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  # Core tests link the core alone; tests of the configuration layer and the tools link it too.
  if(src MATCHES "/unit/(config|tools)/")
    target_link_libraries(${name} PRIVATE armpc_config GTest::gtest_main GTest::gmock)
  elseif(src MATCHES "/unit/runtime/")
    # The runtime's own classes, without a DDS entity: LoopRuntime, its registry, its allocations.
    # Their loops come from the runtime tests' fixtures (tests/integration/runtime).
    target_link_libraries(${name} PRIVATE armpc_runtime GTest::gtest_main GTest::gmock)
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/integration/runtime)
  else()
    target_link_libraries(${name} PRIVATE armpc_core GTest::gtest_main GTest::gmock)
  endif()
  armpc_target_defaults(${name})
  # Paths reach the tests as compile definitions: CMake 3.25's gtest_discover_tests splits a
  # multi-variable ENVIRONMENT property.
  target_compile_definitions(${name} PRIVATE ARMPC_SOURCE_DIR="${CMAKE_SOURCE_DIR}" ARMPC_BINARY_DIR="${CMAKE_BINARY_DIR}"
    ARMPC_LOOPBACK_XML="${ARMPC_LOOPBACK_XML}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "CYCLONEDDS_URI=file://${ARMPC_LOOPBACK_XML}")
endforeach()
# The allocator of the service (tcmalloc in huge pages), linked as the service links it.
armpc_link_allocator(test_huge_pages)
target_link_libraries(test_huge_pages PRIVATE ${CMAKE_DL_LIBS})
# The operator page's formatting is a library of the monitor's.
target_link_libraries(test_monitor_page PRIVATE armpc_monitor_page)
# The supervisor's automatic policy reads Status samples (the wire's C++ mirrors).
target_link_libraries(test_supervisor_auto_policy PRIVATE armpc_wire)
foreach(part layers integration fault netns package soak)
  add_subdirectory(${part})
endforeach()
# The parts a user option turns off (never a missing dependency: that is a configure error).
if(ARMPC_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(ARMPC_BUILD_PYTHON)
  add_subdirectory(python)
endif()

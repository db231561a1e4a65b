# Integration tests: real Cyclone DDS, loopback only.
#
# Every test runs with CYCLONEDDS_URI pointing at deploy/cyclonedds/loopback.xml (lo only,
# no multicast, peer 127.0.0.1) and its own ARMPC_DDS_DOMAIN, so executables running in
# parallel (ctest -j) never see each other's samples, and the build tree's ARMPC_DDS_TAG, so
# two checkouts testing at the same time never see each other either. Tests of one
# executable share its domain and are serialized by a RESOURCE_LOCK on it.
#
# Domain id ranges (keep them apart; each must stay within 0..230):
#   dds/      10..39   (assigned below in file order), and 160..189 for a check that an
#             explicit domain id (own + 150) gets the loopback settings too
#   others:   pick a free range, e.g. runtime 40..69, clients 70..99, fault 100..149
#   tests/package: 200 (the C gateway against a real service)

# armpc_add_dds_test(<target> DOMAIN <id> SOURCES <files...> [LIBRARIES <libs...>])
function(armpc_add_dds_test target)
  cmake_parse_arguments(T "" "DOMAIN" "SOURCES;LIBRARIES" ${ARGN})
  if(NOT DEFINED T_DOMAIN)
    message(FATAL_ERROR "armpc_add_dds_test(${target}): DOMAIN is required")
  endif()
  add_executable(${target} ${T_SOURCES})
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_FUNCTION_LIST_DIR})
  target_link_libraries(${target} PRIVATE ${T_LIBRARIES} GTest::gtest_main GTest::gmock)
  armpc_target_defaults(${target})
  # gtest_add_tests (scanning the sources at configure time) rather than
  # gtest_discover_tests: CMake 3.25's discovery flattens a list-valued ENVIRONMENT
  # property, so only the first variable would reach the test.
  gtest_add_tests(TARGET ${target} SOURCES ${T_SOURCES} TEST_LIST discovered)
  set_tests_properties(${discovered} PROPERTIES
    ENVIRONMENT "CYCLONEDDS_URI=file://${ARMPC_LOOPBACK_XML};ARMPC_DDS_DOMAIN=${T_DOMAIN};ARMPC_DDS_TAG=${ARMPC_TEST_DDS_TAG};ARMPC_SOURCE_DIR=${PROJECT_SOURCE_DIR};ARMPC_BINARY_DIR=${PROJECT_BINARY_DIR}"
    RESOURCE_LOCK armpc_dds_domain_${T_DOMAIN}
    TIMEOUT 180
    LABELS "integration;dds")
endfunction()

# Helper process for the two-process tests: answers measurements with moves.
add_executable(armpc_dds_echo_peer dds/echo_peer.cpp)
target_link_libraries(armpc_dds_echo_peer PRIVATE armpc_dds)
target_compile_definitions(armpc_dds_echo_peer PRIVATE ARMPC_LOOPBACK_XML="${ARMPC_LOOPBACK_XML}")
armpc_target_defaults(armpc_dds_echo_peer)

file(GLOB ARMPC_DDS_INTEGRATION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/dds/test_*.cpp)
list(SORT ARMPC_DDS_INTEGRATION_TESTS)
set(domain 10)
foreach(src ${ARMPC_DDS_INTEGRATION_TESTS})
  get_filename_component(name ${src} NAME_WE)
  armpc_add_dds_test(dds_${name} DOMAIN ${domain} SOURCES ${src} LIBRARIES armpc_dds)
  target_compile_definitions(dds_${name} PRIVATE ARMPC_DDS_ECHO_PEER="$<TARGET_FILE:armpc_dds_echo_peer>")
  add_dependencies(dds_${name} armpc_dds_echo_peer)
  math(EXPR domain "${domain} + 1")
endforeach()

# armpc_add_program_tests(<folder> FIRST_DOMAIN <id> PROGRAMS <targets...>): every
# <folder>/test_*.cpp becomes the DDS test <folder>_<name> (domains from <id> on, in file order),
# linking the runtime, with the runtime tests' helpers on its include path, and knowing where each
# program it starts is: armpc-X as ARMPC_X_EXE, the armpc tool as ARMPC_CLI_EXE (built first).
function(armpc_add_program_tests folder)
  cmake_parse_arguments(T "" "FIRST_DOMAIN" "PROGRAMS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/test_*.cpp)
  list(SORT sources)
  set(domain ${T_FIRST_DOMAIN})
  foreach(src ${sources})
    get_filename_component(name ${src} NAME_WE)
    set(target ${folder}_${name})
    armpc_add_dds_test(${target} DOMAIN ${domain} SOURCES ${src} LIBRARIES armpc_runtime)
    target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/runtime)
    foreach(program ${T_PROGRAMS})
      if(program STREQUAL "armpc")
        set(define ARMPC_CLI_EXE)
      else()
        string(REPLACE "armpc-" "" short ${program})
        string(TOUPPER "ARMPC_${short}_EXE" define)
      endif()
      target_compile_definitions(${target} PRIVATE ${define}="$<TARGET_FILE:${program}>")
      add_dependencies(${target} ${program})
    endforeach()
    math(EXPR domain "${domain} + 1")
  endforeach()
endfunction()

# service/runtime (domains 40..69) and the clients (70..99): one domain per test executable.
armpc_add_program_tests(runtime FIRST_DOMAIN 40 PROGRAMS armpc-service armpc-plant armpc-monitor)
# A failing test with a child process, run by runtime_test_child_process (not by ctest).
add_executable(armpc_child_process_probe runtime/child_process_probe.cpp)
target_include_directories(armpc_child_process_probe PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/runtime)
target_link_libraries(armpc_child_process_probe PRIVATE GTest::gtest_main)
armpc_target_defaults(armpc_child_process_probe)
target_compile_definitions(runtime_test_child_process PRIVATE
  ARMPC_CHILD_PROCESS_PROBE_EXE="$<TARGET_FILE:armpc_child_process_probe>")
add_dependencies(runtime_test_child_process armpc_child_process_probe)
armpc_add_program_tests(clients FIRST_DOMAIN 70 PROGRAMS armpc-service armpc-plant armpc armpc-supervisor armpc-monitor)
# Every program's --version prints the project's version.
target_compile_definitions(clients_test_command_line PRIVATE ARMPC_PROJECT_VERSION="${PROJECT_VERSION}")

# The operator page's browser test: Debian's chromium, headless (deploy/setup.sh installs it).
find_program(ARMPC_CHROMIUM chromium REQUIRED)
target_compile_definitions(clients_test_monitor_page PRIVATE ARMPC_CHROMIUM="${ARMPC_CHROMIUM}"
  ARMPC_BINARY_DIR="${PROJECT_BINARY_DIR}")

# The tutorial (docs/tutorial.md) as a user runs it, domain 99 (the top of the clients' range):
# armpc excite -> armpc-plant --open-loop -> armpc identify -> loops file -> --check-config ->
# armpc-service with armpc-plant in lock-step. The script runs the document's command block.
add_test(NAME clients_tutorial
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/clients/tutorial.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties(clients_tutorial PROPERTIES
  ENVIRONMENT "CYCLONEDDS_URI=file://${ARMPC_LOOPBACK_XML};ARMPC_DDS_DOMAIN=99;ARMPC_DDS_TAG=${ARMPC_TEST_DDS_TAG}"
  RESOURCE_LOCK armpc_dds_domain_99
  TIMEOUT 300
  LABELS "integration;dds")

# DDS Security (domains 190..199): the real service and clients with the builtin plugins and a
# PKI that deploy/security/make-pki.sh makes at test time (needs openssl).
find_program(ARMPC_OPENSSL openssl REQUIRED)
add_executable(armpc_security_probe security/security_probe.cpp)
target_link_libraries(armpc_security_probe PRIVATE armpc_dds)
armpc_target_defaults(armpc_security_probe)
armpc_add_dds_test(security_test_security DOMAIN 190 SOURCES security/test_security.cpp LIBRARIES armpc_runtime)
target_include_directories(security_test_security PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/runtime)
target_compile_definitions(security_test_security PRIVATE
  ARMPC_SERVICE_EXE="$<TARGET_FILE:armpc-service>" ARMPC_PLANT_EXE="$<TARGET_FILE:armpc-plant>"
  ARMPC_SUPERVISOR_EXE="$<TARGET_FILE:armpc-supervisor>" ARMPC_SECURITY_PROBE_EXE="$<TARGET_FILE:armpc_security_probe>"
  ARMPC_MONITOR_EXE="$<TARGET_FILE:armpc-monitor>"
  ARMPC_MAKE_PKI="${PROJECT_SOURCE_DIR}/deploy/security/make-pki.sh"
  ARMPC_SECURE_XML="${PROJECT_SOURCE_DIR}/deploy/cyclonedds/secure.xml"
  ARMPC_LOOPBACK_XML="${ARMPC_LOOPBACK_XML}")
add_dependencies(security_test_security armpc-service armpc-plant armpc-supervisor armpc-monitor armpc_security_probe)

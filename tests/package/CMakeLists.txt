# The Debian package: cpack -G DEB, then its files against what the systemd units expect and a
# dry run of the units (tests/package/check_deb.sh). Needs every installed executable built.
# With the Python module built, its package python3-armpc is checked too.
if(ARMPC_BUILD_PYTHON)
  set(ARMPC_DEB_PYTHON python)
endif()
# The tools it runs (deploy/setup.sh installs them): one missing is a configure error.
foreach(tool dpkg-deb systemd-analyze lintian)
  string(TOUPPER ${tool} var)
  string(REPLACE "-" "_" var ${var})
  find_program(ARMPC_${var} ${tool} REQUIRED)
endforeach()
add_test(NAME package_deb COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_deb.sh ${PROJECT_BINARY_DIR} ${ARMPC_DEB_PYTHON})
set_tests_properties(package_deb PROPERTIES TIMEOUT 900 LABELS "package"
  RESOURCE_LOCK armpc_cpack)
# The installed C++ library (components runtime + dev in a scratch prefix) from an out-of-tree
# project with find_package(armpc) and with pkg-config (tests/package/check_consumer.sh).
add_test(NAME package_consumer COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_consumer.sh ${PROJECT_BINARY_DIR})
set_tests_properties(package_consumer PROPERTIES TIMEOUT 600 LABELS "package")
# The C plant gateway built from the installed tree against a real armpc-service on loopback
# (tests/package/check_gateway.sh; DDS domain 200, see tests/integration/CMakeLists.txt).
# It checks the gateway's moves with the Python module, so it comes with the module.
if(ARMPC_BUILD_PYTHON)
  add_test(NAME package_gateway COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_gateway.sh ${PROJECT_BINARY_DIR})
  set_tests_properties(package_gateway PROPERTIES TIMEOUT 600 LABELS "package;dds"
    ENVIRONMENT "CYCLONEDDS_URI=file://${ARMPC_LOOPBACK_XML};ARMPC_DDS_DOMAIN=200" RESOURCE_LOCK armpc_dds_domain_200)
endif()
# armpc-service runs on tcmalloc (the top CMakeLists.txt says why): the executable needs it, so a
# link that dropped it (an --as-needed default) fails here, not only in a benchmark.
if(NOT ARMPC_SANITIZE)
  add_test(NAME service_allocator
    COMMAND sh -c "readelf -d \"$1\" | grep -q 'NEEDED.*libtcmalloc_minimal' || { echo \"$1 does not link libtcmalloc_minimal\"; exit 1; }"
            service_allocator $<TARGET_FILE:armpc-service>)
  set_tests_properties(service_allocator PROPERTIES LABELS "package")
endif()

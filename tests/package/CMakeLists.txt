# The Debian package: cpack -G DEB, then its files against what the systemd units expect and a
# dry run of the units (tests/package/check_deb.sh). Needs every installed executable built.
add_test(NAME package_deb COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_deb.sh ${PROJECT_BINARY_DIR})
set_tests_properties(package_deb PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 LABELS "package"
  RESOURCE_LOCK armpc_cpack)

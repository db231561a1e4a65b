cmake_minimum_required(VERSION 3.20)
project(armpc VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(ARMPC_BUILD_TESTS "Build the test suite" ON)
option(ARMPC_BUILD_BENCHMARKS "Build the benchmarks under tests/bench" OFF)
option(ARMPC_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(ARMPC_WERROR "Treat warnings as errors on the project's own code" ON)
option(ARMPC_BUILD_FUZZERS "Build the libFuzzer targets under tests/fuzz (clang; see deploy/fuzz.sh)" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
# libsystemd (libsystemd-dev): sd_notify READY and watchdog pings of armpc-service (Type=notify).
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
find_package(NLopt REQUIRED)
# DSDP (libdsdp-dev): the SDP behind the common-Lyapunov certificate; no CMake or pkg-config file.
find_path(DSDP_INCLUDE_DIR dsdp5.h PATH_SUFFIXES dsdp REQUIRED)
find_library(DSDP_LIBRARY dsdp REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(CycloneDDS REQUIRED)

# Warning flags for the project's own targets only (never for third-party headers).
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  # clang's name for GCC's -Wshadow=local (the fuzz build, deploy/fuzz.sh, uses clang).
  set(ARMPC_WARNINGS -Wall -Wextra -Wpedantic -Wshadow-uncaptured-local -Wnon-virtual-dtor)
else()
  set(ARMPC_WARNINGS -Wall -Wextra -Wpedantic -Wshadow=local -Wnon-virtual-dtor)
endif()
if(ARMPC_WERROR)
  list(APPEND ARMPC_WARNINGS -Werror)
endif()
function(armpc_target_defaults target)
  target_compile_options(${target} PRIVATE ${ARMPC_WARNINGS})
  if(ARMPC_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()

set(ARMPC_LOOPBACK_XML ${CMAKE_SOURCE_DIR}/deploy/cyclonedds/loopback.xml)

add_subdirectory(service)
add_subdirectory(clients)

if(ARMPC_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()

if(ARMPC_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()

# ---- Installation and the Debian package (cpack -G DEB) --------------------------------------
# The executables install themselves (install(TARGETS ... DESTINATION bin) beside each target).
# The systemd units (deploy/systemd) name /usr/bin/armpc-*, /etc/armpc/armpc.env and
# /usr/share/armpc/cyclonedds/*.xml, so the package installs under the prefix /usr and puts the
# site configuration in /etc/armpc (absolute: /etc, not /usr/etc). docs/deploy.md describes
# the layout; tests/package/check_deb.sh checks it against the units.
set(ARMPC_SYSCONF_DIR /etc/armpc)
# `install` and cpack do not build the whole tree (every test) first: build the executables
# (or everything), then package. A missing executable fails the install, naming it.
set(CMAKE_SKIP_INSTALL_ALL_DEPENDENCY ON)
set(ARMPC_SITE_FILES
  deploy/site/armpc.env deploy/site/service-line1.yaml deploy/site/service-line2.yaml
  deploy/site/plant.yaml deploy/site/line1-sim.yaml deploy/site/line2-sim.yaml deploy/site/supervisor.yaml)
install(FILES ${ARMPC_SITE_FILES} DESTINATION ${ARMPC_SYSCONF_DIR} COMPONENT runtime)
install(FILES deploy/systemd/armpc-service.service deploy/systemd/armpc-plant.service
              deploy/systemd/armpc-supervisor.service
        DESTINATION lib/systemd/system COMPONENT runtime)
# The sandbox shared by the three units (a prefix drop-in: applies to every armpc-*.service).
install(FILES deploy/systemd/armpc-.service.d/10-sandbox.conf
        DESTINATION lib/systemd/system/armpc-.service.d COMPONENT runtime)
install(FILES deploy/cyclonedds/loopback.xml deploy/cyclonedds/multihost.xml
        DESTINATION share/armpc/cyclonedds COMPONENT runtime)
install(DIRECTORY deploy/examples/ DESTINATION share/armpc/examples COMPONENT runtime FILES_MATCHING PATTERN "*.yaml")
install(FILES README.md DESTINATION share/doc/armpc COMPONENT runtime)
install(DIRECTORY docs/ DESTINATION share/doc/armpc/docs COMPONENT runtime)

# Everything under /etc/armpc is a conffile: an upgrade keeps the site's edits.
set(ARMPC_CONFFILES "")
foreach(f ${ARMPC_SITE_FILES})
  get_filename_component(name ${f} NAME)
  string(APPEND ARMPC_CONFFILES "${ARMPC_SYSCONF_DIR}/${name}\n")
endforeach()
file(WRITE ${CMAKE_BINARY_DIR}/debian/conffiles "${ARMPC_CONFFILES}")

set(CPACK_PACKAGE_NAME armpc)
set(CPACK_PACKAGE_VENDOR "armpc")
set(CPACK_PACKAGE_CONTACT "armpc maintainers")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "ARMarkov model predictive control service over Cyclone DDS")
set(CPACK_PACKAGE_DESCRIPTION
  "armpc-service hosts constrained ARMarkov MPC loops over Cyclone DDS; armpc-plant (plant gateway), armpc-supervisor (alpha blending), armpc-monitor and the offline tool armpc; systemd units and multi-host Cyclone DDS configuration.")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
# Stripped executables (the build keeps its debug information).
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
# Library dependencies from the binaries (dpkg-shlibdeps): libddsc, Ipopt, NLopt, yaml-cpp, ...
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# Named as well, so the package states what the certificate's SDP needs even without shlibs.
set(CPACK_DEBIAN_PACKAGE_DEPENDS "libdsdp-5.8gf, libsystemd0, libcpp-httplib0.11")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${CMAKE_BINARY_DIR}/debian/conffiles)
set(CPACK_GENERATOR DEB)
include(CPack)

cmake_minimum_required(VERSION 3.20)
# RelWithDebInfo with line tables only (-g1): backtraces keep function names and lines, and the
# Eigen-heavy sources compile with about 40 % less CPU than with full -g (certificate.cpp: 42 s
# -> 26 s of CPU, objects 8x smaller). Initial cache values: an existing build keeps its flags.
set(CMAKE_C_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG" CACHE STRING "Flags of RelWithDebInfo builds (C)")
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG" CACHE STRING "Flags of RelWithDebInfo builds (C++)")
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
# The Python module (clients/python), its tests and its package python3-armpc. Off by default
# in a sanitizer build only: the module would need the sanitizer runtime loaded before the
# interpreter starts. Asking for both is a configure error, not a silently missing module.
if(ARMPC_SANITIZE)
  set(ARMPC_BUILD_PYTHON_DEFAULT OFF)
else()
  set(ARMPC_BUILD_PYTHON_DEFAULT ON)
endif()
option(ARMPC_BUILD_PYTHON "Build the armpc Python module (pybind11-dev, python3-dev, python3-numpy)" ${ARMPC_BUILD_PYTHON_DEFAULT})
if(ARMPC_BUILD_PYTHON AND ARMPC_SANITIZE)
  message(FATAL_ERROR "ARMPC_SANITIZE=ON cannot build the Python module: configure with -DARMPC_BUILD_PYTHON=OFF")
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
# libsystemd (libsystemd-dev): sd_notify READY and watchdog pings of armpc-service (Type=notify).
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
find_package(NLopt REQUIRED)
# DSDP (libdsdp-dev): the SDP behind the common-Lyapunov certificate; no CMake or pkg-config file.
find_path(DSDP_INCLUDE_DIR dsdp5.h PATH_SUFFIXES dsdp REQUIRED)
find_library(DSDP_LIBRARY dsdp REQUIRED)
# As an imported target so that the installed armpc::core names it (armpcConfig.cmake finds it again).
add_library(armpc::dsdp UNKNOWN IMPORTED)
set_target_properties(armpc::dsdp PROPERTIES IMPORTED_LOCATION ${DSDP_LIBRARY})
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(CycloneDDS REQUIRED)
# tcmalloc (libtcmalloc-minimal4; its header for the system allocator from libgoogle-perftools-dev) is the allocator of
# armpc-service and of the load driver. Cyclone allocates and frees a sample's serialization per
# write and frees it on its own threads: with glibc's malloc that was a fifth of a worker's time
# at thousands of loops, and 35 % of the service's CPU per sample (docs/performance-notes.md).
# A sanitizer build keeps the sanitizer's allocator (a user option, not a missing dependency).
if(NOT ARMPC_SANITIZE)
  find_library(ARMPC_TCMALLOC NAMES tcmalloc_minimal libtcmalloc_minimal.so.4 REQUIRED)
endif()
function(armpc_link_allocator target)
  if(NOT ARMPC_SANITIZE)
    # Linked even though nothing names a symbol of it: it replaces malloc for the whole process.
    target_link_libraries(${target} PRIVATE -Wl,--push-state,--no-as-needed ${ARMPC_TCMALLOC} -Wl,--pop-state)
    # Its memory in transparent huge pages (the file says why).
    target_sources(${target} PRIVATE ${PROJECT_SOURCE_DIR}/service/allocator/huge_pages.cpp)
  endif()
endfunction()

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
    # GCC 12 reports std::regex's std::function members as maybe uninitialized in a sanitized
    # build (a false positive inside libstdc++'s regex compiler, not in our code).
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
      $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()

# armpc_include_root(<target>): the library's include root in the build tree, a directory of its
# own holding one symbolic link named after the library's source directory (armpc_core:
# core -> service/core). So a source sees "runtime/..." only through a library it links: a
# wrong-way include (core, config, wire or dds including the runtime; a client including it)
# fails to compile, and the build enforces the layers of docs/design.md section 2. The check
# layers_include_roots (tests/layers) compiles such includes with each layer's own flags.
function(armpc_include_root target)
  set(root ${PROJECT_BINARY_DIR}/include_roots/${target})
  get_filename_component(name ${CMAKE_CURRENT_SOURCE_DIR} NAME)
  file(MAKE_DIRECTORY ${root})
  file(CREATE_LINK ${CMAKE_CURRENT_SOURCE_DIR} ${root}/${name} SYMBOLIC)
  target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${root}>)
endfunction()

set(ARMPC_LOOPBACK_XML ${CMAKE_SOURCE_DIR}/deploy/cyclonedds/loopback.xml)

# Executables and files installed without a COMPONENT belong to the runtime package.
set(CMAKE_INSTALL_DEFAULT_COMPONENT_NAME runtime)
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
# The plant integration kit: the wire types, every DDS configuration, the PKI script.
install(FILES idl/armpc.idl DESTINATION share/armpc/idl COMPONENT runtime)
install(FILES deploy/cyclonedds/secure.xml DESTINATION share/armpc/cyclonedds COMPONENT runtime)
install(PROGRAMS deploy/security/make-pki.sh DESTINATION share/armpc/security COMPONENT runtime)
# The plant gateway in C, as source to build against the installed tree (clients/gateway).
install(FILES clients/gateway/CMakeLists.txt clients/gateway/gateway.c DESTINATION share/doc/armpc-dev/gateway COMPONENT dev)
install(FILES README.md DESTINATION share/doc/armpc COMPONENT runtime)
install(DIRECTORY docs/ DESTINATION share/doc/armpc/docs COMPONENT runtime)

# ---- The installed C++ library (component dev: armpc-dev) -------------------------------------
# armpc::core (the mathematics), armpc::config (YAML files into core structs), armpc::wire (the
# generated wire types and their C++ mirrors) and armpc::dds (the RAII layer a C++ gateway
# uses). Headers under include/armpc, so a consumer writes #include <armpc/core/...>.
include(CMakePackageConfigHelpers)
set(ARMPC_CMAKE_DIR lib/cmake/armpc)
set(ARMPC_EXPORTED armpc_core armpc_config armpc_wire armpc_dds)
foreach(t ${ARMPC_EXPORTED})
  string(REPLACE "armpc_" "" name ${t})
  set_target_properties(${t} PROPERTIES EXPORT_NAME ${name})
endforeach()
install(TARGETS ${ARMPC_EXPORTED} EXPORT armpcTargets ARCHIVE DESTINATION lib COMPONENT dev
        INCLUDES DESTINATION include)
install(EXPORT armpcTargets NAMESPACE armpc:: DESTINATION ${ARMPC_CMAKE_DIR} COMPONENT dev)
# A stripped install (cpack) drops the static libraries' debug information, as Debian does
# (dh_strip --strip-debug): several hundred MB of DWARF in a RelWithDebInfo build.
foreach(t ${ARMPC_EXPORTED})
  install(CODE "if(CMAKE_INSTALL_DO_STRIP)
    execute_process(COMMAND \"${CMAKE_STRIP}\" --strip-debug \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/lib/$<TARGET_FILE_NAME:${t}>\" COMMAND_ERROR_IS_FATAL ANY)
  endif()" COMPONENT dev)
endforeach()
foreach(part core config wire dds)
  install(DIRECTORY service/${part} DESTINATION include/armpc COMPONENT dev FILES_MATCHING PATTERN "*.hpp")
endforeach()
install(FILES ${CMAKE_BINARY_DIR}/service/wire/armpc.h DESTINATION include/armpc COMPONENT dev)
configure_package_config_file(deploy/package/armpcConfig.cmake.in ${CMAKE_BINARY_DIR}/armpcConfig.cmake
  INSTALL_DESTINATION ${ARMPC_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_BINARY_DIR}/armpcConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/armpcConfig.cmake ${CMAKE_BINARY_DIR}/armpcConfigVersion.cmake
        DESTINATION ${ARMPC_CMAKE_DIR} COMPONENT dev)
configure_file(deploy/package/armpc.pc.in ${CMAKE_BINARY_DIR}/armpc.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/armpc.pc DESTINATION lib/pkgconfig COMPONENT dev)

# Debian wants "Name <address>" (lintian: malformed-contact); the project has no address of its
# own, so a build for distribution sets one (docs/deploy.md).
set(ARMPC_DEB_MAINTAINER "armpc maintainers" CACHE STRING "Maintainer of the .deb packages: Name <address>")
# Every package carries the licences of what it links, and a changelog (Debian policy 12.5, 12.7).
set(ARMPC_DEB_PACKAGES runtime armpc dev armpc-dev python python3-armpc)
string(TIMESTAMP ARMPC_BUILD_DATE "%a, %d %b %Y %H:%M:%S +0000" UTC)
file(WRITE ${CMAKE_BINARY_DIR}/debian/changelog
  "armpc (${PROJECT_VERSION}) unstable; urgency=medium\n\n  * Built from the armpc source tree.\n\n -- ${ARMPC_DEB_MAINTAINER}  ${ARMPC_BUILD_DATE}\n")
execute_process(COMMAND gzip -9nf -k ${CMAKE_BINARY_DIR}/debian/changelog)
while(ARMPC_DEB_PACKAGES)
  list(POP_FRONT ARMPC_DEB_PACKAGES component package)
  install(FILES deploy/package/copyright ${CMAKE_BINARY_DIR}/debian/changelog.gz
          DESTINATION share/doc/${package} COMPONENT ${component})
endwhile()

# Everything under /etc/armpc is a conffile: an upgrade keeps the site's edits.
set(ARMPC_CONFFILES "")
foreach(f ${ARMPC_SITE_FILES})
  get_filename_component(name ${f} NAME)
  string(APPEND ARMPC_CONFFILES "${ARMPC_SYSCONF_DIR}/${name}\n")
endforeach()
file(WRITE ${CMAKE_BINARY_DIR}/debian/conffiles "${ARMPC_CONFFILES}")

set(CPACK_PACKAGE_NAME armpc)
# Three packages: armpc (programs, units, configurations, IDL, docs), armpc-dev (headers, static
# libraries, CMake and pkg-config files), python3-armpc (the Python module).
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL runtime dev)
if(ARMPC_BUILD_PYTHON)
  list(APPEND CPACK_COMPONENTS_ALL python)
endif()
set(CPACK_DEBIAN_RUNTIME_PACKAGE_NAME armpc)
set(CPACK_DEBIAN_DEV_PACKAGE_NAME armpc-dev)
set(CPACK_DEBIAN_PYTHON_PACKAGE_NAME python3-armpc)
set(CPACK_DEBIAN_DEV_PACKAGE_SECTION libdevel)
set(CPACK_DEBIAN_PYTHON_PACKAGE_SECTION python)
# Each package's first description line is its synopsis (so CPACK_PACKAGE_DESCRIPTION_SUMMARY,
# which CPack would put before every component's, stays unset).
set(CPACK_COMPONENT_RUNTIME_DESCRIPTION "ARMarkov model predictive control service over Cyclone DDS
armpc-service hosts constrained ARMarkov MPC loops over Cyclone DDS;
armpc-plant (plant gateway), armpc-supervisor (alpha blending), armpc-monitor
and the offline tool armpc; systemd units, Cyclone DDS configurations and the
IDL of the wire.")
set(CPACK_COMPONENT_DEV_DESCRIPTION "armpc: C++ headers, static libraries, CMake and pkg-config files
Headers under include/armpc and the static libraries armpc::core,
armpc::config, armpc::wire and armpc::dds, with armpcConfig.cmake and
armpc.pc, for building against the ARMarkov MPC core and the armpc DDS wire;
the source of a plant gateway in C.")
set(CPACK_COMPONENT_PYTHON_DESCRIPTION "armpc: Python 3 module over the ARMarkov MPC core
Models, identification, controller design, closed-loop simulation, analysis
(LQG curve, robustness bounds, the stability certificate) and the constrained
move solver, with numpy arrays in and out.")
# The development files build against the same Debian libraries the package was built with.
set(CPACK_DEBIAN_DEV_PACKAGE_DEPENDS
  "armpc (= ${PROJECT_VERSION}), libeigen3-dev, coinor-libipopt-dev, libnlopt-dev, libdsdp-dev, libyaml-cpp-dev, libcli11-dev, cyclonedds-dev, pkg-config")
set(CPACK_DEBIAN_PYTHON_PACKAGE_DEPENDS "python3 (>= 3.11), python3 (<< 3.12), python3-numpy")
set(CPACK_DEBIAN_PYTHON_PACKAGE_SUGGESTS "python3-matplotlib")
set(CPACK_PACKAGE_VENDOR "armpc")
set(CPACK_PACKAGE_CONTACT "${ARMPC_DEB_MAINTAINER}")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
# Stripped executables (the build keeps its debug information).
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
# Library dependencies from the binaries (dpkg-shlibdeps): libddsc, Ipopt, NLopt, yaml-cpp, ...
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# Named as well, so the package states what the certificate's SDP needs even without shlibs.
set(CPACK_DEBIAN_PACKAGE_DEPENDS "libdsdp-5.8gf")
# gnuplot draws the plots of `armpc analyze --out` and `armpc-monitor plot` (armpc package only).
# libsystemd0: sd_notify of armpc-service (READY, watchdog); libcpp-httplib0.11: armpc-monitor serve.
# libtcmalloc-minimal4: armpc-service's allocator.
set(CPACK_DEBIAN_RUNTIME_PACKAGE_DEPENDS
  "${CPACK_DEBIAN_PACKAGE_DEPENDS}, libsystemd0, libcpp-httplib0.11, libtcmalloc-minimal4, gnuplot-nox | gnuplot")
set(CPACK_DEBIAN_RUNTIME_PACKAGE_CONTROL_EXTRA ${CMAKE_BINARY_DIR}/debian/conffiles)
set(CPACK_GENERATOR DEB)
include(CPack)

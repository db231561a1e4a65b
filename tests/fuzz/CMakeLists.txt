# libFuzzer targets (clang only). deploy/fuzz.sh configures a separate build directory with
# -fsanitize=fuzzer-no-link,address,undefined and links these with -fsanitize=fuzzer.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "ARMPC_BUILD_FUZZERS needs clang (CC=clang-14 CXX=clang++-14): run deploy/fuzz.sh")
endif()
# armpc_fuzz_include_roots(<target> <PUBLIC|PRIVATE> <libraries...>): the include roots of the
# libraries whose sources <target> compiles itself (build/include_roots/<library>: one link per
# library), as linking them would give, never the whole service/ tree: a wrong-way include fails
# here as it does in the rest of the build.
function(armpc_fuzz_include_roots target scope)
  foreach(library ${ARGN})
    target_include_directories(${target} ${scope} $<TARGET_PROPERTY:${library},INTERFACE_INCLUDE_DIRECTORIES>)
  endforeach()
endfunction()
set(ARMPC_FUZZ_CORE_LIBRARY "" CACHE FILEPATH
  "libarmpc_core.a of another build to link instead of compiling the core with the fuzz flags")
if(ARMPC_FUZZ_CORE_LIBRARY)
  # The code under test (service/config, runtime/loop_runtime.cpp) is compiled here with the fuzz
  # flags; the mathematics come prebuilt and uninstrumented (deploy/fuzz.sh --core-from).
  file(GLOB fuzz_config_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/service/config/*.cpp)
  add_library(fuzz_code_under_test STATIC ${fuzz_config_sources} ${PROJECT_SOURCE_DIR}/service/runtime/loop_runtime.cpp
    ${PROJECT_SOURCE_DIR}/service/runtime/certificate_cache.cpp)
  armpc_fuzz_include_roots(fuzz_code_under_test PUBLIC armpc_core armpc_config armpc_wire armpc_runtime)
  # config::version() (command_line.cpp) is the release number: service/config sets it as a
  # property of that source, which holds only for the targets of its own directory.
  target_compile_definitions(fuzz_code_under_test PRIVATE ARMPC_VERSION="${PROJECT_VERSION}")
  # The prebuilt core's own dependencies come along by name (a library file carries none).
  target_link_libraries(fuzz_code_under_test PUBLIC ${ARMPC_FUZZ_CORE_LIBRARY} Eigen3::Eigen PkgConfig::IPOPT
    NLopt::nlopt armpc::dsdp yaml-cpp spdlog::spdlog)
  armpc_target_defaults(fuzz_code_under_test)
  set(fuzz_config_lib fuzz_code_under_test)
  set(fuzz_runtime_lib fuzz_code_under_test)
else()
  set(fuzz_config_lib armpc_config)
  set(fuzz_runtime_lib armpc_runtime)
endif()
add_executable(fuzz_config fuzz_config.cpp)
target_link_libraries(fuzz_config PRIVATE ${fuzz_config_lib})
add_executable(fuzz_sample_validator fuzz_sample_validator.cpp)
target_link_libraries(fuzz_sample_validator PRIVATE ${fuzz_runtime_lib})
# The wire's strings: the identifier syntax and the monitor's recording reader, compiled from
# their sources alone (no core, no DDS), so this target builds in seconds.
add_executable(fuzz_wire_strings fuzz_wire_strings.cpp ${PROJECT_SOURCE_DIR}/service/config/identifier.cpp
  ${PROJECT_SOURCE_DIR}/clients/monitor/recording.cpp)
armpc_fuzz_include_roots(fuzz_wire_strings PRIVATE armpc_config)
target_include_directories(fuzz_wire_strings PRIVATE ${PROJECT_SOURCE_DIR}/clients/monitor)
foreach(target fuzz_config fuzz_sample_validator fuzz_wire_strings)
  armpc_target_defaults(${target})
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()

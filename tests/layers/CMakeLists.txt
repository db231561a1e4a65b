# The build enforces the layers (docs/design.md section 2): one-line probes compiled with each
# layer's own compile command (compile_commands.json) must see the layer's headers and must not
# find the headers of the layers above it (tests/layers/check_include_roots.py).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME layers_include_roots
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_include_roots.py ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
# About 20 s of CPU (the own-header probes parse Eigen); minutes on a loaded machine.
set_tests_properties(layers_include_roots PROPERTIES TIMEOUT 900 LABELS "layers")
# The sources are as clang-format writes them (.clang-format at the top of the repository).
find_program(ARMPC_CLANG_FORMAT NAMES clang-format-14 REQUIRED)
add_test(NAME source_format
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_format.py ${ARMPC_CLANG_FORMAT} ${PROJECT_SOURCE_DIR})
set_tests_properties(source_format PROPERTIES TIMEOUT 300 LABELS "layers")

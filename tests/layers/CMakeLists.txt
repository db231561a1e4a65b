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
# No function of service/ or clients/ is longer than 80 lines without a `// Long: <reason>`
# comment (docs/design.md section 8); function_length_allow.txt names the ones left for now.
add_test(NAME layers_function_length
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_function_length.py ${PROJECT_SOURCE_DIR}
    --allow ${CMAKE_CURRENT_SOURCE_DIR}/function_length_allow.txt)
set_tests_properties(layers_function_length PROPERTIES TIMEOUT 120 LABELS "layers")
# The check itself: it fails on a fixture's long function and agrees with universal-ctags, an
# independent parser, on where every function of the tree ends.
find_program(ARMPC_CTAGS NAMES ctags-universal universal-ctags REQUIRED)
add_test(NAME layers_function_length_checker
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_check_function_length.py ${ARMPC_CTAGS} ${PROJECT_SOURCE_DIR})
set_tests_properties(layers_function_length_checker PROPERTIES TIMEOUT 120 LABELS "layers")

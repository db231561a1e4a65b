# The pytest suite of the Python module (clients/python/tests): the module from the build tree
# (build/python) against independent computations and against the C++ tools on the shipped
# examples; the example script of docs/python.md writes its plot.
# Added with the module (ARMPC_BUILD_PYTHON, tests/CMakeLists.txt).
execute_process(COMMAND ${ARMPC_PYTHON_EXECUTABLE} -c "import pytest, numpy" RESULT_VARIABLE ARMPC_PYTEST_MISSING OUTPUT_QUIET ERROR_QUIET)
if(ARMPC_PYTEST_MISSING)
  message(FATAL_ERROR "${ARMPC_PYTHON_EXECUTABLE} lacks pytest or numpy: install python3-pytest python3-numpy (deploy/setup.sh)")
endif()
set(ARMPC_PYTHON_ENV "PYTHONPATH=${CMAKE_BINARY_DIR}/python;ARMPC_CLI_EXE=$<TARGET_FILE:armpc>;ARMPC_SOURCE_DIR=${PROJECT_SOURCE_DIR};MPLBACKEND=Agg")
add_test(NAME python_pytest
  COMMAND ${ARMPC_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/clients/python/tests)
set_tests_properties(python_pytest PROPERTIES ENVIRONMENT "${ARMPC_PYTHON_ENV}" TIMEOUT 900 LABELS "python")

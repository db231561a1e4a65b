# The armpc Python module (pybind11 over armpc::core and armpc::config): the package `armpc`,
# built into build/python/armpc (PYTHONPATH=build/python) and installed by the python3-armpc
# package into Debian's dist-packages. Built unless -DARMPC_BUILD_PYTHON=OFF (the top-level
# CMakeLists.txt); pybind11 missing is a configure error.
# Debian's interpreter by default (its dist-packages is where the package installs the module;
# a pyenv or virtualenv python3 first on PATH has neither numpy nor Debian's ABI).
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.6 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "pybind11 not found: install pybind11-dev (deploy/setup.sh), or configure with -DARMPC_BUILD_PYTHON=OFF")
endif()
set(ARMPC_PYTHON_DIR ${CMAKE_BINARY_DIR}/python/armpc)
# NO_EXTRAS: no LTO (a long link on a shared build machine); the package strips the module.
pybind11_add_module(armpc_python MODULE NO_EXTRAS src/module.cpp src/model.cpp src/ident.cpp src/control.cpp src/analysis.cpp)
set_target_properties(armpc_python PROPERTIES OUTPUT_NAME _armpc LIBRARY_OUTPUT_DIRECTORY ${ARMPC_PYTHON_DIR})
target_link_libraries(armpc_python PRIVATE armpc_config)
armpc_target_defaults(armpc_python)
configure_file(armpc/__init__.py ${ARMPC_PYTHON_DIR}/__init__.py @ONLY)
# Where Debian's python3 looks for packages of the distribution (prefix /usr in the .deb).
set(ARMPC_PYTHON_INSTALL_DIR lib/python3/dist-packages/armpc)
install(TARGETS armpc_python LIBRARY DESTINATION ${ARMPC_PYTHON_INSTALL_DIR} COMPONENT python)
install(FILES ${ARMPC_PYTHON_DIR}/__init__.py DESTINATION ${ARMPC_PYTHON_INSTALL_DIR} COMPONENT python)
install(DIRECTORY examples/ DESTINATION share/doc/python3-armpc/examples COMPONENT python FILES_MATCHING PATTERN "*.py")
# The interpreter of the module, for its tests (tests/python).
set(ARMPC_PYTHON_EXECUTABLE ${Python_EXECUTABLE} CACHE INTERNAL "Python interpreter of the armpc module")

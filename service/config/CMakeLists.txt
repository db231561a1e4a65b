# YAML -> validated core structs; errors name the key and the line.
file(GLOB ARMPC_CONFIG_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(armpc_config STATIC ${ARMPC_CONFIG_SOURCES})
armpc_include_root(armpc_config)
target_link_libraries(armpc_config PUBLIC armpc_core yaml-cpp CLI11::CLI11)
# config::version() (command_line.cpp): the one place the release number enters the code.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/command_line.cpp PROPERTIES
  COMPILE_DEFINITIONS ARMPC_VERSION="${PROJECT_VERSION}")
set_target_properties(armpc_config PROPERTIES POSITION_INDEPENDENT_CODE ON)
armpc_target_defaults(armpc_config)

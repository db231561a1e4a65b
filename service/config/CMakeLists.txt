# YAML -> validated core structs; errors name the key and the line.
file(GLOB ARMPC_CONFIG_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(armpc_config STATIC ${ARMPC_CONFIG_SOURCES})
target_include_directories(armpc_config PUBLIC ${CMAKE_SOURCE_DIR}/service)
target_link_libraries(armpc_config PUBLIC armpc_core yaml-cpp)
set_target_properties(armpc_config PROPERTIES POSITION_INDEPENDENT_CODE ON)
armpc_target_defaults(armpc_config)

# armpc: the offline tool (simulate, identify, design, analyze, tune). One source per subcommand.
file(GLOB ARMPC_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(armpc ${ARMPC_TOOL_SOURCES})
target_link_libraries(armpc PRIVATE armpc_config CLI11::CLI11 spdlog::spdlog)
target_include_directories(armpc PRIVATE ${CMAKE_SOURCE_DIR}/clients)
armpc_target_defaults(armpc)
install(TARGETS armpc RUNTIME DESTINATION bin)

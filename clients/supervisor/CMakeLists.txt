# armpc-supervisor: set / schedule alpha of a loop through Tuning, acknowledged by Status.
add_executable(armpc-supervisor supervisor.cpp)
target_link_libraries(armpc-supervisor PRIVATE armpc_config armpc_dds CLI11::CLI11 spdlog::spdlog)
armpc_target_defaults(armpc-supervisor)
install(TARGETS armpc-supervisor RUNTIME DESTINATION bin)

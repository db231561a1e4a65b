# armpc-monitor: live table of every loop's Status, recording to CSV, gnuplot of a recording.
add_executable(armpc-monitor monitor.cpp recording.cpp)
target_link_libraries(armpc-monitor PRIVATE armpc_dds armpc_runtime CLI11::CLI11 spdlog::spdlog)
target_include_directories(armpc-monitor PRIVATE ${CMAKE_SOURCE_DIR}/clients)
armpc_target_defaults(armpc-monitor)
install(TARGETS armpc-monitor RUNTIME DESTINATION bin)

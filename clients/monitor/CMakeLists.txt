# armpc-monitor: live table of every loop's Status, recording to CSV, gnuplot of a recording.
# cpp-httplib (libcpp-httplib-dev): `armpc-monitor serve`.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
add_executable(armpc-monitor monitor.cpp recording.cpp metrics.cpp)
target_link_libraries(armpc-monitor PRIVATE armpc_dds armpc_runtime CLI11::CLI11 spdlog::spdlog PkgConfig::HTTPLIB)
target_include_directories(armpc-monitor PRIVATE ${CMAKE_SOURCE_DIR}/clients)
armpc_target_defaults(armpc-monitor)
install(TARGETS armpc-monitor RUNTIME DESTINATION bin)

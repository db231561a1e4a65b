# armpc-monitor: live table of every loop's Status, recording to CSV, gnuplot of a recording.
# cpp-httplib (libcpp-httplib-dev): `armpc-monitor serve`.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# The operator page's formatting (HTML, its script, the event JSON): no DDS, no HTTP; unit tested.
add_library(armpc_monitor_page STATIC page.cpp)
target_link_libraries(armpc_monitor_page PUBLIC armpc_wire)
target_include_directories(armpc_monitor_page PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
armpc_target_defaults(armpc_monitor_page)
add_executable(armpc-monitor monitor.cpp recording.cpp metrics.cpp)
target_link_libraries(armpc-monitor PRIVATE armpc_monitor_page armpc_dds CLI11::CLI11 spdlog::spdlog PkgConfig::HTTPLIB)
target_include_directories(armpc-monitor PRIVATE ${CMAKE_SOURCE_DIR}/clients)
armpc_target_defaults(armpc-monitor)
install(TARGETS armpc-monitor RUNTIME DESTINATION bin)

# service/runtime: a loop's life (validate -> step -> answer), the loop registry, and the DDS
# wiring of armpc-service on top of it.
find_package(Threads REQUIRED)
add_library(armpc_runtime STATIC
  certificate_cache.cpp
  loop_runtime.cpp
  registry.cpp
  service.cpp
  standby.cpp
  systemd_notifier.cpp
  trend.cpp
  performance_monitor.cpp)
armpc_include_root(armpc_runtime)
target_link_libraries(armpc_runtime PUBLIC armpc_core armpc_config armpc_dds spdlog::spdlog Threads::Threads PkgConfig::SYSTEMD)
set_target_properties(armpc_runtime PROPERTIES POSITION_INDEPENDENT_CODE ON)
armpc_target_defaults(armpc_runtime)

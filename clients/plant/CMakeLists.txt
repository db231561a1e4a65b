# armpc-plant: simulated plant or CSV replay on the armpc wire (lock-step or real-time).
if(NOT TARGET armpc_config OR NOT TARGET armpc_dds)
  return()
endif()
find_package(Threads REQUIRED)
add_executable(armpc-plant plant.cpp)
target_link_libraries(armpc-plant PRIVATE armpc_config armpc_dds CLI11::CLI11 spdlog::spdlog Threads::Threads)
armpc_target_defaults(armpc-plant)
install(TARGETS armpc-plant RUNTIME DESTINATION bin)

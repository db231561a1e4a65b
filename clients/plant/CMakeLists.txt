# armpc-plant: simulated plant or CSV replay on the armpc wire (lock-step or real-time).
find_package(Threads REQUIRED)
# The fault injector of the measurement path, also linked by the fault tests.
add_library(armpc_plant_faults STATIC fault_injector.cpp)
target_include_directories(armpc_plant_faults PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(armpc_plant_faults PUBLIC armpc_core)
armpc_target_defaults(armpc_plant_faults)
add_executable(armpc-plant plant.cpp)
target_link_libraries(armpc-plant PRIVATE armpc_plant_faults armpc_config armpc_dds CLI11::CLI11 spdlog::spdlog Threads::Threads)
armpc_target_defaults(armpc-plant)
install(TARGETS armpc-plant RUNTIME DESTINATION bin)

# Soak driver (deploy/soak.sh runs the full 1e6-sample soak); a 20k-sample version is in ctest
# (label soak, domain 211).
add_executable(armpc_soak_driver soak_driver.cpp)
target_link_libraries(armpc_soak_driver PRIVATE armpc_config armpc_dds CLI11::CLI11)
armpc_target_defaults(armpc_soak_driver)
set(soak_rss)
if(ARMPC_SANITIZE)
  # ASan's quarantine holds freed memory back, so RSS grows by design: check everything else.
  set(soak_rss --rss-tolerance 100)
endif()
add_test(NAME soak_short COMMAND ${PROJECT_SOURCE_DIR}/deploy/soak.sh --samples 20000 --build ${PROJECT_BINARY_DIR}
  --domain 211 --no-build -- --rss-every 1000 --fault-every 20 --tuning-every 500 --setpoint-every 250 ${soak_rss})
set_tests_properties(soak_short PROPERTIES TIMEOUT 300 LABELS "soak;dds" RESOURCE_LOCK armpc_dds_domain_211)

# libarmpc_core: pure mathematics over Eigen (qp/ adds Ipopt and NLopt, the certificate DSDP).
# No DDS, no files, no threads. Each subfolder's sources are picked up by glob so that
# parts can grow independently.
file(GLOB ARMPC_CORE_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/model/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/ident/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/control/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/qp/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/analysis/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/sim/*.cpp)
add_library(armpc_core STATIC ${ARMPC_CORE_SOURCES})
# Installed, the headers live in include/armpc (<armpc/core/...>); their own includes
# ("core/...", "config/...") resolve through include/armpc.
armpc_include_root(armpc_core)
target_include_directories(armpc_core PUBLIC $<INSTALL_INTERFACE:include> $<INSTALL_INTERFACE:include/armpc>)
target_link_libraries(armpc_core PUBLIC Eigen3::Eigen PRIVATE PkgConfig::IPOPT NLopt::nlopt armpc::dsdp)
target_include_directories(armpc_core SYSTEM PRIVATE ${DSDP_INCLUDE_DIR})
set_target_properties(armpc_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
armpc_target_defaults(armpc_core)

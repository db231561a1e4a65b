# service/dds: the generated wire types and a thin RAII layer over the Cyclone DDS C API.

# idlc's target is an INTERFACE library that compiles armpc.c into every consumer; linking
# it from two libraries of one executable would define the descriptors twice. armpc_wire
# compiles it exactly once: link armpc_wire (or armpc_dds), never armpc_idl directly.
idlc_generate(TARGET armpc_idl FILES ${PROJECT_SOURCE_DIR}/idl/armpc.idl DEFAULT_EXTENSIBILITY final)
add_library(armpc_wire STATIC)
# armpc.c is compiled into armpc_wire, so an installed armpc_wire needs nothing of armpc_idl.
target_link_libraries(armpc_wire PRIVATE $<BUILD_INTERFACE:armpc_idl> PUBLIC CycloneDDS::ddsc)
target_include_directories(armpc_wire PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}> $<INSTALL_INTERFACE:include/armpc>)
set_target_properties(armpc_wire PROPERTIES POSITION_INDEPENDENT_CODE ON)
if(ARMPC_SANITIZE)
  target_compile_options(armpc_wire PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(armpc_wire INTERFACE -fsanitize=address,undefined)
endif()

add_library(armpc_dds STATIC
  convert.cpp
  entity.cpp
  error.cpp
  qos.cpp
  status.cpp)
target_include_directories(armpc_dds PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/service>)
target_link_libraries(armpc_dds PUBLIC armpc_wire CycloneDDS::ddsc)
set_target_properties(armpc_dds PROPERTIES POSITION_INDEPENDENT_CODE ON)
armpc_target_defaults(armpc_dds)

# service/dds: a thin RAII layer over the Cyclone DDS C API, every QoS, and the conversion
# between the wire's C types and their C++ mirrors (both in service/wire).

add_library(armpc_dds STATIC
  convert.cpp
  entity.cpp
  error.cpp
  qos.cpp
  status.cpp)
armpc_include_root(armpc_dds)
target_link_libraries(armpc_dds PUBLIC armpc_wire CycloneDDS::ddsc)
set_target_properties(armpc_dds PROPERTIES POSITION_INDEPENDENT_CODE ON)
armpc_target_defaults(armpc_dds)

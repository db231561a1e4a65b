# service/wire: the vocabulary on the wire, in its two spellings: the C types idlc generates from
# idl/armpc.idl (armpc.h) and their plain C++ mirrors (wire/messages.hpp, no DDS header). Below
# both service/dds (which converts between the two) and service/runtime, so that neither the
# DDS layer nor a client that only formats samples depends on the runtime.

# idlc's target is an INTERFACE library that compiles armpc.c into every consumer; linking
# it from two libraries of one executable would define the descriptors twice. armpc_wire
# compiles it exactly once: link armpc_wire (or armpc_dds), never armpc_idl directly.
idlc_generate(TARGET armpc_idl FILES ${PROJECT_SOURCE_DIR}/idl/armpc.idl DEFAULT_EXTENSIBILITY final)
add_library(armpc_wire STATIC)
# armpc.c is compiled into armpc_wire, so an installed armpc_wire needs nothing of armpc_idl.
# The mirrors bound their strings by config::identifier_max_length and carry the core's
# CertificateLevel.
target_link_libraries(armpc_wire PRIVATE $<BUILD_INTERFACE:armpc_idl> PUBLIC CycloneDDS::ddsc armpc_config)
armpc_include_root(armpc_wire)
target_include_directories(armpc_wire PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}> $<INSTALL_INTERFACE:include/armpc>)
set_target_properties(armpc_wire PROPERTIES POSITION_INDEPENDENT_CODE ON)
if(ARMPC_SANITIZE)
  target_compile_options(armpc_wire PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(armpc_wire INTERFACE -fsanitize=address,undefined)
endif()

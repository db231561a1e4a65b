# armpc-gateway: a plant gateway in plain C against an installed armpc (package armpc-dev):
# the wire types come from the installed IDL (armpc_IDL_FILE) through Cyclone's idlc, the rest
# is Cyclone's C API. Built on its own, outside the armpc tree:
#   cmake -S /usr/share/doc/armpc-dev/gateway -B build-gw && cmake --build build-gw
cmake_minimum_required(VERSION 3.20)
project(armpc_gateway LANGUAGES C)
set(CMAKE_C_STANDARD 11)
find_package(armpc 0.1 REQUIRED CONFIG)
find_package(CycloneDDS REQUIRED)
idlc_generate(TARGET armpc_gateway_wire FILES ${armpc_IDL_FILE} DEFAULT_EXTENSIBILITY final)
add_executable(armpc-gateway gateway.c)
target_link_libraries(armpc-gateway PRIVATE armpc_gateway_wire CycloneDDS::ddsc)
target_compile_options(armpc-gateway PRIVATE -Wall -Wextra -Wpedantic -Werror)

# An out-of-tree project that uses the installed armpc (tests/package/check_consumer.sh builds it
# against a scratch prefix): find_package(armpc) and the four exported libraries.
cmake_minimum_required(VERSION 3.20)
project(armpc_consumer LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(armpc 0.1 REQUIRED CONFIG)
add_executable(armpc_consumer consumer.cpp)
target_link_libraries(armpc_consumer PRIVATE armpc::core armpc::config armpc::dds)
target_compile_options(armpc_consumer PRIVATE -Wall -Wextra -Werror)
target_compile_definitions(armpc_consumer PRIVATE ARMPC_IDL_FILE="${armpc_IDL_FILE}")

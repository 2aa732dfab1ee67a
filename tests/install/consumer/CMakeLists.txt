# A project using an installed blendedpc (tests/install/install_test.sh).
cmake_minimum_required(VERSION 3.21)
project(blendedpc_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(blendedpc 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE blendedpc::blendedpc)

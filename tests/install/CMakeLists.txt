# A consumer of the installed package (tests/install/run_consumer.sh builds it against an
# install prefix): find_package(prt) and one executable linking the bake and CPCA.
cmake_minimum_required(VERSION 3.22)
project(prt_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(prt 0.1 REQUIRED)
add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE prt::bake prt::cpca)

# A tiny downstream project: checks that an installed orient is found with find_package and works.
cmake_minimum_required(VERSION 3.25)
project(orient_consumer LANGUAGES CXX)
find_package(orient 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE orient::orient)

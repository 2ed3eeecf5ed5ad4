# A tiny downstream project: checks that an installed orient is found with find_package, that its
# class layouts are the library's whatever the consumer's -march (CI builds this twice: default
# flags and -DCMAKE_CXX_FLAGS=-march=native), and that filters driven from here give the library's
# own results (main.cpp).
cmake_minimum_required(VERSION 3.25)
project(orient_consumer LANGUAGES CXX)
find_package(orient 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE orient::orient)

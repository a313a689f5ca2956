# The compiled parts of Flyalong: one Python extension, `services.native._native`, built by
# `make install` (native/build.py); how an extension is compiled and linked: extension.cmake.
cmake_minimum_required(VERSION 3.22)
project(flyalong_native LANGUAGES CXX)
include(${CMAKE_CURRENT_SOURCE_DIR}/extension.cmake)

file(GLOB SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
flyalong_extension(_native ${SOURCES})

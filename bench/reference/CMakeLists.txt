# bench/kinematics.py's reference evaluation, compiled as the core is (native/extension.cmake:
# the same pin wheel, the same flags); built by the bench into build/bench-reference, cached.
cmake_minimum_required(VERSION 3.22)
project(flyalong_bench_reference LANGUAGES CXX)
include(${CMAKE_CURRENT_SOURCE_DIR}/../../native/extension.cmake)

flyalong_extension(_reference ${CMAKE_CURRENT_SOURCE_DIR}/reference.cpp)
# native/lu6.hpp: the core's own 6×6 LU, shared.
target_include_directories(_reference PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../native)

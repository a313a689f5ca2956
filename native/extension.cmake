# How a compiled part of Flyalong is built: one Python extension module against the `pin`
# wheel's own headers, libraries and CMake configuration (its cmeel prefix), so it shares
# Pinocchio's objects with the Python bindings (a pin.Model passed from Python is the C++ object
# itself, through Boost.Python). Included by native/CMakeLists.txt (the core) and by
# bench/reference/CMakeLists.txt (bench/kinematics.py's reference evaluation), so that the
# bench's bound is compiled exactly as the core is.
cmake_policy(SET CMP0167 NEW)  # Boost from its own CMake config (the cmeel-boost wheel has one)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
find_package(pinocchio REQUIRED)
find_package(eigenpy REQUIRED)

function(flyalong_extension name)
  Python3_add_library(${name} MODULE ${ARGN})
  target_link_libraries(${name} PRIVATE pinocchio::pinocchio_default pinocchio::pinocchio_collision
                        eigenpy::eigenpy)
  # The Python loop is the oracle: no contraction into fused multiply-adds, no fast-math, so the
  # C++ follows the same IEEE operations in the same order wherever it can.
  target_compile_options(${name} PRIVATE -O2 -ffp-contract=off -fvisibility=hidden)
  # The libraries live in the wheels' prefix: found there at run time (an RPATH to where they
  # were linked from), the very files Pinocchio's Python bindings load.
  set_target_properties(${name} PROPERTIES INSTALL_RPATH_USE_LINK_PATH TRUE)
  install(TARGETS ${name} LIBRARY DESTINATION .)
endfunction()

# Hand-written (shipped in the flexarm_sym package, copied by `flexarm codegen`): the same
# libraries and programs as the Makefile, for CMake >= 3.13 and any C99 compiler.
#   cmake -S . -B build && cmake --build build && ctest --test-dir build
# To use the controller in your project: add_subdirectory(this folder) and link flexarm (or
# flexarm_f for the float build).
cmake_minimum_required(VERSION 3.13)
project(flexarm_controller C)
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  # the generated code's rounding is what validate-c checks: no FMA contraction
  add_compile_options(-ffp-contract=off -Wall -Wextra -Wno-unused-parameter)
endif()
find_library(M_LIBRARY m)

add_library(flexarm STATIC flexarm.c flexarm_controller.c)
add_library(flexarm_f STATIC flexarm_f.c flexarm_f_controller.c)
target_include_directories(flexarm PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(flexarm_f PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
if(M_LIBRARY)
  target_link_libraries(flexarm PUBLIC ${M_LIBRARY})
  target_link_libraries(flexarm_f PUBLIC ${M_LIBRARY})
endif()

# the specialised build (`flexarm codegen --specialize`), when the folder has one
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/flexarm_spec.c)
  add_library(flexarm_spec STATIC flexarm_spec.c flexarm_spec_controller.c flexarm_dp54.c flexarm_dop853.c flexarm_adams.c)
  target_include_directories(flexarm_spec PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  if(M_LIBRARY)
    target_link_libraries(flexarm_spec PUBLIC ${M_LIBRARY})
  endif()
  add_executable(spec_rollout spec_rollout.c)
  target_link_libraries(spec_rollout flexarm_spec)
endif()

add_executable(flexarm_main main.c)
target_link_libraries(flexarm_main flexarm)
add_executable(flexarm_sil flexarm_sil.c)
target_link_libraries(flexarm_sil flexarm flexarm_f)
# test_controller counts heap calls through GNU ld's --wrap: built where that linker is
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang" AND NOT APPLE)
  add_executable(test_controller test_controller.c)
  target_link_libraries(test_controller flexarm flexarm_f)
  target_link_options(test_controller PRIVATE "-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free")
  set(FLEXARM_HAVE_TEST_CONTROLLER ON)
endif()

# the p file of this folder (flexarm_params.mk: PARAMS = params_<name>.txt)
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/flexarm_params.mk _params REGEX "^PARAMS = ")
string(REGEX REPLACE "^PARAMS = " "" FLEXARM_PARAMS "${_params}")
enable_testing()
if(FLEXARM_HAVE_TEST_CONTROLLER)
  add_test(NAME test_controller COMMAND test_controller ${CMAKE_CURRENT_SOURCE_DIR}/${FLEXARM_PARAMS})
endif()
add_test(NAME sil COMMAND flexarm_sil ${CMAKE_CURRENT_SOURCE_DIR}/${FLEXARM_PARAMS} 20 2.5e-4)

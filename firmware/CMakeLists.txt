# Betty CM-2+ firmware.
#   host (default): core + host port, ctest (plain and ASan+UBSan), libbetty_pid.so
#   AVR:  -DCMAKE_TOOLCHAIN_FILE=<abs>/firmware/cmake/avr-gcc.cmake -> betty_firmware.elf/.hex
cmake_minimum_required(VERSION 3.20)
project(betty_firmware C ASM)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)

find_package(Python3 COMPONENTS Interpreter REQUIRED)

set(BETTY_REPO_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/..)
set(BETTY_YAML ${BETTY_REPO_ROOT}/betty_description/config/betty.yaml)
set(BETTY_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(BETTY_WARNINGS -Wall -Wextra -Werror)

# Joint limits compiled in from betty.yaml (never a hand-kept copy).
add_custom_command(
  OUTPUT ${BETTY_GEN_DIR}/betty_limits.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${BETTY_GEN_DIR}
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tools/gen_limits.py
          --out ${BETTY_GEN_DIR}/betty_limits.h
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/gen_limits.py ${BETTY_YAML}
          ${BETTY_REPO_ROOT}/betty_description/betty_description/model.py
  COMMENT "Generating betty_limits.h from betty.yaml"
  VERBATIM)
add_custom_target(betty_limits DEPENDS ${BETTY_GEN_DIR}/betty_limits.h)

set(BETTY_CORE_SOURCES
  src/queue.c
  src/proto.c
  src/dxl.c
  src/pid.c
  src/kernel.c
  src/tasks.c)

if(BETTY_AVR)
  include(port/atmega128/avr.cmake)
else()
  include(port/host/host.cmake)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/sim/CMakeLists.txt)
    add_subdirectory(sim)
  endif()
endif()

# simavr harness: the CM-2+ in simulation (host build only). See README.md.
#   betty_simavr        the harness (links libsimavr and libelf from Debian)
#   test_sim_servo      host test of the virtual servos (ctest)
#   test/sim_echo.elf   self-test AVR programs (avr-gcc, when it is installed)
#   test/sim_relay.elf
cmake_minimum_required(VERSION 3.16)
if(NOT DEFINED PROJECT_NAME)
  project(betty_sim C)
  enable_testing()
endif()

if(CMAKE_CROSSCOMPILING)
  return()  # the harness runs on the host; nothing to build for the AVR here
endif()

find_path(SIMAVR_INCLUDE_DIR simavr/sim_avr.h)
find_library(SIMAVR_LIBRARY simavr)
find_library(ELF_LIBRARY elf)
if(NOT SIMAVR_INCLUDE_DIR OR NOT SIMAVR_LIBRARY OR NOT ELF_LIBRARY)
  message(WARNING "simavr harness skipped: install libsimavr-dev and libelf-dev (found "
                  "include=${SIMAVR_INCLUDE_DIR} simavr=${SIMAVR_LIBRARY} elf=${ELF_LIBRARY})")
  return()
endif()

if(NOT Python3_EXECUTABLE)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
endif()

set(BETTY_YAML ${CMAKE_CURRENT_SOURCE_DIR}/../../betty_description/config/betty.yaml)
set(SIM_PARAMS_H ${CMAKE_CURRENT_BINARY_DIR}/generated/sim_servo_params.h)
add_custom_command(
  OUTPUT ${SIM_PARAMS_H}
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/gen_servo_params.py
          ${SIM_PARAMS_H} ${BETTY_YAML}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gen_servo_params.py ${BETTY_YAML}
  COMMENT "Generating sim_servo_params.h from betty.yaml")

set(SIM_WARNINGS -Wall -Wextra -Werror)

add_library(sim_servo STATIC sim_servo.c ${SIM_PARAMS_H})
target_include_directories(sim_servo PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
                                            ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_compile_options(sim_servo PRIVATE ${SIM_WARNINGS})
set_target_properties(sim_servo PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_link_libraries(sim_servo PUBLIC m)

add_executable(betty_simavr betty_simavr.c)
target_include_directories(betty_simavr PRIVATE ${SIMAVR_INCLUDE_DIR})
# simavr's headers are not -Wextra clean: keep -Werror for our code, not theirs
target_compile_options(betty_simavr PRIVATE ${SIM_WARNINGS} -Wno-unused-parameter)
target_link_libraries(betty_simavr PRIVATE sim_servo ${SIMAVR_LIBRARY} ${ELF_LIBRARY} util)
set_target_properties(betty_simavr PROPERTIES
  C_STANDARD 11 C_STANDARD_REQUIRED ON
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})

add_executable(test_sim_servo test/test_sim_servo.c)
target_link_libraries(test_sim_servo PRIVATE sim_servo)
target_compile_options(test_sim_servo PRIVATE ${SIM_WARNINGS})
set_target_properties(test_sim_servo PROPERTIES
  C_STANDARD 11 C_STANDARD_REQUIRED ON
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
add_test(NAME sim_servo COMMAND test_sim_servo)

find_program(SIM_AVR_GCC avr-gcc)
if(SIM_AVR_GCC)
  set(SIM_SELFTEST_SRC ${CMAKE_CURRENT_SOURCE_DIR}/test/sim_selftest.c)
  set(SIM_AVR_FLAGS -mmcu=atmega128 -DF_CPU=16000000UL -Os -std=gnu11
                    -Wall -Wextra -Werror)
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/test)
  foreach(variant echo relay)
    if(variant STREQUAL relay)
      set(relay_flag -DRELAY=1)
    else()
      set(relay_flag -DRELAY=0)
    endif()
    set(elf ${CMAKE_CURRENT_BINARY_DIR}/test/sim_${variant}.elf)
    add_custom_command(
      OUTPUT ${elf}
      COMMAND ${SIM_AVR_GCC} ${SIM_AVR_FLAGS} ${relay_flag} -o ${elf} ${SIM_SELFTEST_SRC}
      DEPENDS ${SIM_SELFTEST_SRC}
      COMMENT "avr-gcc sim_${variant}.elf (harness self-test)")
    list(APPEND SIM_SELFTEST_ELVES ${elf})
  endforeach()
  add_custom_target(sim_selftest_elves ALL DEPENDS ${SIM_SELFTEST_ELVES})
else()
  message(STATUS "avr-gcc not found: the harness self-test programs are not built")
endif()

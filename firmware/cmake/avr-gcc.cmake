# Toolchain file: cross-compile the firmware for the CM-2+ (ATmega128 at 16 MHz) with avr-gcc.
#   cmake -S firmware -B build/firmware-avr -DCMAKE_TOOLCHAIN_FILE=<abs>/firmware/cmake/avr-gcc.cmake
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR avr)

find_program(AVR_GCC avr-gcc REQUIRED)
find_program(AVR_OBJCOPY avr-objcopy REQUIRED)
find_program(AVR_SIZE avr-size REQUIRED)
find_program(AVR_OBJDUMP avr-objdump)

set(CMAKE_C_COMPILER ${AVR_GCC})
set(CMAKE_ASM_COMPILER ${AVR_GCC})
# a static library needs no linker run, so CMake's compiler check works without a board
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

set(AVR_MCU atmega128 CACHE STRING "avr-gcc -mmcu")
set(AVR_F_CPU 16000000UL CACHE STRING "CPU clock [Hz] (F_CPU)")
set(BETTY_AVR ON CACHE BOOL "building for the ATmega128" FORCE)

set(CMAKE_C_FLAGS_INIT "-mmcu=${AVR_MCU} -DF_CPU=${AVR_F_CPU} -Os")
set(CMAKE_ASM_FLAGS_INIT "-mmcu=${AVR_MCU} -DF_CPU=${AVR_F_CPU}")
set(CMAKE_EXE_LINKER_FLAGS_INIT "-mmcu=${AVR_MCU}")

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)

# AVR build: betty_firmware.elf / .hex for the ATmega128, with a size report and a check of
# the memory targets (flash <= 16 KB; static RAM, task stacks included, <= 2 KB).
set(BETTY_FLASH_MAX 16384)
set(BETTY_RAM_MAX 2048)

add_executable(betty_firmware.elf
  ${BETTY_CORE_SOURCES}
  port/atmega128/port_avr.c
  port/atmega128/switch.S
  port/atmega128/main.c)
add_dependencies(betty_firmware.elf betty_limits)
target_include_directories(betty_firmware.elf PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR}/port/atmega128 ${BETTY_GEN_DIR})
# MCU, clock and -Os on the target itself, so a CMAKE_C_FLAGS given on the command line
# cannot drop them
target_compile_options(betty_firmware.elf PRIVATE -mmcu=${AVR_MCU}
  $<$<COMPILE_LANGUAGE:C>:-Os ${BETTY_WARNINGS} -ffunction-sections -fdata-sections
                          -fstack-usage>
  $<$<COMPILE_LANGUAGE:ASM>:-Wall -Werror>)
target_compile_definitions(betty_firmware.elf PRIVATE F_CPU=${AVR_F_CPU})
target_link_options(betty_firmware.elf PRIVATE -mmcu=${AVR_MCU} -Wl,--gc-sections
  -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/betty_firmware.map)
set_target_properties(betty_firmware.elf PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

add_custom_command(TARGET betty_firmware.elf POST_BUILD
  COMMAND ${AVR_OBJCOPY} -O ihex -R .eeprom
          ${CMAKE_BINARY_DIR}/betty_firmware.elf ${CMAKE_BINARY_DIR}/betty_firmware.hex
  COMMAND ${CMAKE_COMMAND} -DAVR_SIZE=${AVR_SIZE}
          -DELF=${CMAKE_BINARY_DIR}/betty_firmware.elf
          -DFLASH_MAX=${BETTY_FLASH_MAX} -DRAM_MAX=${BETTY_RAM_MAX}
          -DREPORT=${CMAKE_BINARY_DIR}/size_report.txt
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_size.cmake
  COMMENT "betty_firmware.hex and the size check"
  VERBATIM)

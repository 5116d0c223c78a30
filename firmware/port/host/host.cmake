# Host build: the portable core with port/host, the host tests (twice: plain, and under
# AddressSanitizer + UndefinedBehaviorSanitizer) and libbetty_pid.so for the MuJoCo twin.
enable_testing()

set(BETTY_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all
    -fno-omit-frame-pointer)
set(BETTY_HOST_SOURCES ${BETTY_CORE_SOURCES} port/host/port_host.c)
set(BETTY_INCLUDES ${CMAKE_CURRENT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR}/port/host
    ${BETTY_GEN_DIR})

# The core twice: plain and sanitized (every test links one of them).
foreach(variant plain asan)
  add_library(betty_core_${variant} STATIC ${BETTY_HOST_SOURCES})
  add_dependencies(betty_core_${variant} betty_limits)
  target_include_directories(betty_core_${variant} PUBLIC ${BETTY_INCLUDES})
  target_compile_options(betty_core_${variant} PRIVATE ${BETTY_WARNINGS})
  target_compile_definitions(betty_core_${variant} PUBLIC BETTY_HOST=1 F_CPU=16000000UL)
  if(variant STREQUAL "asan")
    target_compile_options(betty_core_${variant} PUBLIC ${BETTY_SANITIZE})
    target_link_options(betty_core_${variant} PUBLIC ${BETTY_SANITIZE})
  endif()
endforeach()

# One test file per module; each runs plain and under the sanitizers.
set(BETTY_HOST_TESTS queue protocol dxl pid kernel tasks)
foreach(module ${BETTY_HOST_TESTS})
  foreach(variant plain asan)
    set(exe test_${module}_${variant})
    add_executable(${exe} test/test_${module}.c)
    target_link_libraries(${exe} PRIVATE betty_core_${variant})
    target_compile_options(${exe} PRIVATE ${BETTY_WARNINGS})
    target_compile_definitions(${exe} PRIVATE
      BETTY_VECTORS_PATH="${CMAKE_CURRENT_SOURCE_DIR}/test/vectors.txt" _POSIX_C_SOURCE=200809L)
    if(variant STREQUAL "plain")
      add_test(NAME ${module} COMMAND ${exe})
    else()
      add_test(NAME ${module}_asan_ubsan COMMAND ${exe})
      set_tests_properties(${module}_asan_ubsan PROPERTIES
        ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1")
    endif()
  endforeach()
endforeach()

# libbetty_pid.so: the firmware's PID for the MuJoCo twin (ctypes), from the same pid.c.
add_library(betty_pid SHARED src/pid.c)
target_include_directories(betty_pid PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_options(betty_pid PRIVATE ${BETTY_WARNINGS})
set_target_properties(betty_pid PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}
  C_VISIBILITY_PRESET default)

# The ctypes view of the library matches the C structs (sizes and a control step).
add_test(NAME pid_ctypes
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test/check_pid_ctypes.py
          $<TARGET_FILE:betty_pid>)

# The committed vectors are exactly what the generator writes from PROTOCOL.md's tables.
add_test(NAME vectors_up_to_date
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tools/gen_vectors.py --check)

# A queue whose size is not a power of two must not compile (the check is static).
add_test(NAME queue_size_rejected_at_compile_time
  COMMAND ${CMAKE_C_COMPILER} -std=c11 -fsyntax-only -I${CMAKE_CURRENT_SOURCE_DIR}/src
          ${CMAKE_CURRENT_SOURCE_DIR}/test/queue_bad_size.c)
set_tests_properties(queue_size_rejected_at_compile_time PROPERTIES
  PASS_REGULAR_EXPRESSION "size must be a power of two")

# Stack high-water marks of the AVR firmware under traffic, in simavr (needs libsimavr and
# the AVR build; skipped when either is missing).
find_path(BETTY_SIMAVR_INCLUDE simavr/sim_avr.h)
find_library(BETTY_SIMAVR_LIB simavr)
find_library(BETTY_ELF_LIB elf)
find_program(BETTY_AVR_NM avr-nm)
set(BETTY_AVR_ELF ${BETTY_REPO_ROOT}/build/firmware-avr/betty_firmware.elf CACHE FILEPATH
    "AVR firmware the stack probe runs")
if(BETTY_SIMAVR_INCLUDE AND BETTY_SIMAVR_LIB AND BETTY_ELF_LIB AND BETTY_AVR_NM)
  # The PC script and minimal servo bus both tools run the firmware against
  add_library(soak_link STATIC tools/soak_link.c)
  target_include_directories(soak_link PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tools
                                              ${BETTY_SIMAVR_INCLUDE})
  # simavr's headers are not -Wextra clean: -Werror for these files, not for theirs
  target_compile_options(soak_link PUBLIC ${BETTY_WARNINGS} -Wno-unused-parameter)
  target_link_libraries(soak_link PUBLIC ${BETTY_SIMAVR_LIB} ${BETTY_ELF_LIB})
  add_executable(stack_probe tools/stack_probe.c)
  target_link_libraries(stack_probe PRIVATE soak_link)
  add_test(NAME avr_stack_headroom
    COMMAND sh -c "test -f '${BETTY_AVR_ELF}' || exit 77; \
${BETTY_AVR_NM} -S '${BETTY_AVR_ELF}' | $<TARGET_FILE:stack_probe> '${BETTY_AVR_ELF}' 4")
  set_tests_properties(avr_stack_headroom PROPERTIES SKIP_RETURN_CODE 77)
  # The bus never wedges under a PC link that never pauses (40 s simulated, ~15 s here)
  add_executable(bus_soak tools/bus_soak.c)
  target_link_libraries(bus_soak PRIVATE soak_link)
  add_test(NAME avr_bus_soak
    COMMAND sh -c "test -f '${BETTY_AVR_ELF}' || exit 77; \
$<TARGET_FILE:bus_soak> '${BETTY_AVR_ELF}' 40")
  set_tests_properties(avr_bus_soak PROPERTIES SKIP_RETURN_CODE 77)
endif()

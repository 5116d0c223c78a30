# Betty: the two commands.
#   make demo   the main job: `betty draw` on the MuJoCo twin with the bundled photo -> out/
#   make test   every test: ctest (firmware, host and AVR-in-simavr) and pytest (all Python)
# Both run scripts/setup.sh first, which installs what is missing and is a quick check after.

VENV := .venv
PY := $(VENV)/bin/python
FW_HOST := build/firmware-host
FW_AVR := build/firmware-avr
OUT ?= out

.PHONY: demo test setup firmware firmware-host firmware-avr clean

demo: setup firmware
	MUJOCO_GL=egl $(VENV)/bin/betty draw --out $(OUT)

test: setup firmware
	@status=0; \
	echo "== ctest (firmware) =="; \
	ctest --test-dir $(FW_HOST) --output-on-failure || status=1; \
	echo "== pytest (python) =="; \
	MUJOCO_GL=egl $(PY) -m pytest || status=1; \
	exit $$status

setup:
	@scripts/setup.sh

firmware: firmware-host firmware-avr

firmware-host: setup
	@cmake -S firmware -B $(FW_HOST) -DPython3_EXECUTABLE=$(abspath $(PY)) >/dev/null
	@cmake --build $(FW_HOST) --parallel 2 -- --no-print-directory

firmware-avr: setup
	@cmake -S firmware -B $(FW_AVR) -DCMAKE_TOOLCHAIN_FILE=$(abspath firmware/cmake/avr-gcc.cmake) \
	  -DPython3_EXECUTABLE=$(abspath $(PY)) >/dev/null
	@cmake --build $(FW_AVR) --parallel 2 -- --no-print-directory

clean:
	rm -rf build $(OUT)

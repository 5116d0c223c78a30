#!/bin/sh
# Stack high-water marks of the four tasks: run the AVR firmware in plain simavr (no servos
# attached, so every READ_DATA times out; the PC link is idle) under avr-gdb for a few
# seconds of wall time, then count the untouched paint (0xA5) at the bottom of each stack.
#   firmware/tools/stack_probe.sh [build/firmware-avr/betty_firmware.elf] [seconds]
set -eu
ELF=${1:-build/firmware-avr/betty_firmware.elf}
SECONDS_RUN=${2:-8}
PORT=1234
simavr -m atmega128 -f 16000000 -g "$ELF" >/dev/null 2>&1 &
SIM=$!
trap 'kill $SIM 2>/dev/null || true' EXIT
sleep 1
avr-nm -S "$ELF" | python3 -c '
import sys
for line in sys.stdin:
    f = line.split()
    if len(f) == 4 and f[3].startswith("stack_"):
        a, n = int(f[0], 16), int(f[1], 16)
        print(f"dump binary memory /tmp/betty_{f[3]}.bin {a:#x} {a + n:#x}")
' > /tmp/betty_stack_probe.gdb
timeout -s INT "$SECONDS_RUN" avr-gdb -q -batch -ex "target remote :$PORT" -ex continue \
  -x /tmp/betty_stack_probe.gdb "$ELF" >/dev/null 2>&1 || true
for s in stack_idle stack_pc stack_servo stack_torque; do
  python3 - "$s" <<'PY'
import sys
name = sys.argv[1]
data = open(f'/tmp/betty_{name}.bin', 'rb').read()
unused = next((i for i, b in enumerate(data) if b != 0xA5), len(data))
print(f'{name:14s} size {len(data):4d} B  used {len(data) - unused:4d} B  '
      f'untouched {unused:4d} B')
PY
done

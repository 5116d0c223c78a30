"""The simavr harness on its own, with its self-test AVR programs (firmware/sim/test/).

sim_echo.elf echoes USART1; sim_relay.elf relays USART1 <-> the Dynamixel bus, so these
tests prove the pty and the virtual servos without the Betty firmware.
"""
import pathlib
import sys
import time

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import simavr_harness  # noqa: E402

ECHO = simavr_harness.SELFTEST_ECHO_ELF
RELAY = simavr_harness.SELFTEST_RELAY_ELF


def _skip_unless_built(elf):
    simavr_harness.skip_unless_runnable(elf)


def _read_exactly(port, n, timeout_s=5.0) -> bytes:
    data = bytearray()
    deadline = time.monotonic() + timeout_s
    while len(data) < n and time.monotonic() < deadline:
        data += port.read(n - len(data))
    return bytes(data)


def dxl_packet(servo_id, instruction, params=()) -> bytes:
    body = [servo_id, len(params) + 2, instruction, *params]
    return bytes([0xFF, 0xFF, *body, ~sum(body) & 0xFF])


def test_echo_through_the_pty_survives_reopening(tmp_path):
    _skip_unless_built(ECHO)
    pc_log = tmp_path / 'pc.log'
    payload = bytes(range(256))
    with simavr_harness.SimavrHarness(ECHO, realtime=False, pc_log=pc_log) as sim:
        assert sim.port.startswith('/dev/pts/')
        with sim.serial() as port:
            port.write(payload)
            assert _read_exactly(port, len(payload)) == payload
        # the PC closes the port: the harness keeps running and serves the next open
        time.sleep(0.05)
        assert sim.alive
        with sim.serial() as port:
            port.write(b'again')
            assert _read_exactly(port, 5) == b'again'
        sim.flush_logs()
        state = sim.state()
        assert state.pc['rx_bytes'] == len(payload) + 5
        assert state.pc['tx_bytes'] == len(payload) + 5
    assert sim.returncode == 0
    assert sim.exit_line.startswith('EXIT reason=quit')
    rows = simavr_harness.read_pc_log(pc_log)
    arrivals = [c for c, d, _ in rows if d == 'pc>fw'][:len(payload)]
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:])]
    # a byte of 11 bits at UBRR 16: (16 + 1) * 16 * 11 = 2992 cycles, never faster
    assert min(gaps) >= 2992
    assert [b for _, d, b in rows if d == 'fw>pc'][:len(payload)] == list(payload)


def test_relay_reaches_virtual_servos(tmp_path):
    _skip_unless_built(RELAY)
    bus_log = tmp_path / 'bus.log'
    params = [30, 4]
    for servo_id in range(1, 11):
        goal = 400 + 10 * servo_id
        params += [servo_id, goal & 0xFF, goal >> 8, 0, 0]
    sync = dxl_packet(0xFE, 0x83, params)
    read = dxl_packet(7, 0x02, [30, 2])
    bad = bytearray(dxl_packet(3, 0x01))
    bad[-1] ^= 0xFF
    with simavr_harness.SimavrHarness(RELAY, realtime=False, bus_log=bus_log,
                                      args=('--servo-error', '9:4')) as sim:
        with sim.serial(timeout=0.2) as port:
            port.write(sync)
            port.write(read)
            reply = _read_exactly(port, 8)
            port.write(bytes(bad))
            checksum_reply = _read_exactly(port, 6)
            port.write(dxl_packet(9, 0x01))
            ping9 = _read_exactly(port, 6)
        state = sim.state()
    goal7 = 470
    assert reply == dxl_packet(7, 0x00, [goal7 & 0xFF, goal7 >> 8])
    assert checksum_reply == dxl_packet(3, 0x10)          # error bit 4: checksum
    assert ping9 == dxl_packet(9, 0x04)                   # injected overheating bit
    assert [state.servos[i]['goal'] for i in range(1, 11)] == [400 + 10 * i
                                                               for i in range(1, 11)]
    packets = simavr_harness.read_bus_log(bus_log)
    sent = [p for p in packets if p.direction == 'fw>bus']
    assert sent[0].data == sync and sent[0].note == ''
    assert sent[1].data == read
    answers = [p for p in packets if p.direction == 'bus>fw']
    assert answers[0].data == reply
    # the answer starts after the Return Delay Time: 250 x 2 us = 8000 cycles
    assert answers[0].start_cycle - sent[1].end_cycle >= 8000
    assert answers[0].pins == '01'                         # relay listens (PE3) by then


def test_time_limit_and_missing_firmware(tmp_path):
    _skip_unless_built(ECHO)
    sim = simavr_harness.SimavrHarness(ECHO, realtime=False, time_limit_s=0.05).start()
    assert sim.wait(10) == 0
    assert sim.exit_line.startswith('EXIT reason=time-limit')
    assert sim.final_state.cycle >= 0.05 * simavr_harness.F_CPU_HZ
    with pytest.raises(simavr_harness.HarnessError, match='not built'):
        simavr_harness.SimavrHarness(tmp_path / 'nothing.elf').start()

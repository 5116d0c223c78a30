"""`betty drum --robot` on the real AVR firmware in simavr: drum_node -> bridge_node -> the
firmware -> the harness's virtual servos; the hits are found in the servos' own position
reports, as on the robot, where no pad reports to Betty."""
import json
import pathlib
import subprocess
import sys
import wave

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import simavr_harness  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
BETTY = pathlib.Path(sys.prefix) / 'bin' / 'betty'

pytestmark = simavr_harness.sil_mark()


def test_betty_drums_through_the_bridge_on_the_firmware(tmp_path):
    pattern = ROOT / 'betty_kinematics' / 'patterns' / 'rock_fill_100.txt'
    with simavr_harness.SimavrHarness() as sim:
        result = subprocess.run([str(BETTY), 'drum', str(pattern), '--robot', '--port',
                                 sim.port, '--out', str(tmp_path)],
                                capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    hits = json.loads((tmp_path / 'hits.json').read_text())
    assert hits['hardware'] == 'bridge' and hits['exit']['code'] == 0
    assert 'Present Position reports' in hits['hit_source']
    assert all(code == 0 for code in hits['node_exit_codes'].values())
    notes = hits['notes']
    assert len(notes) == 22
    # every note reached its pad with the planned hand, and nothing else touched a pad
    for row in notes:
        assert row['actual'] is not None, f'missed: {row["planned"]}'
        assert row['right_pad'], row
    assert hits['extra'] == []
    assert {r['actual']['arm'] for r in notes if r['planned']['pad'] == 'snare'} == \
        {'right', 'left'}
    errors_ms = 1000 * np.array([r['error_s'] for r in notes])
    print(f'robot SIL timing error: median {np.median(errors_ms):.1f} ms, '
          f'max |error| {np.abs(errors_ms).max():.1f} ms')
    with wave.open(str(tmp_path / 'hits.wav')) as w:
        assert w.getnframes() > 0
    assert (tmp_path / 'timing.png').stat().st_size > 20_000

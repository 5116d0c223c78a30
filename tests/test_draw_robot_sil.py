"""`betty draw --robot` on the real AVR firmware in simavr: the same job, bridge_node in place
of the twin, the virtual servos of the harness in place of Betty's arm."""
import json
import pathlib
import subprocess
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import simavr_harness  # noqa: E402

BETTY = pathlib.Path(sys.prefix) / 'bin' / 'betty'

pytestmark = simavr_harness.sil_mark()


def test_betty_draws_through_the_bridge_on_the_firmware(tmp_path):
    with simavr_harness.SimavrHarness() as sim:
        home_goal = sim.state().servos[7]['goal']
        result = subprocess.run([str(BETTY), 'draw', '--robot', '--port', sim.port, '--out',
                                 str(tmp_path)], capture_output=True, text=True, timeout=600)
        servos = sim.state().servos
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['hardware'] == 'bridge' and report['exit']['code'] == 0
    assert all(code == 0 for code in report['node_exit_codes'].values())
    # the servos' own position reports say the pen drew the plan
    assert report['fidelity_vs_plan']['chamfer_mm'] <= 1.5, report['fidelity_vs_plan']
    assert report['kernel']['tick_hz'] > 10          # the firmware's PID left 10 Hz
    assert report['peak_torque']['r_shoulder_frontal']['peak_nm'] > 0
    assert servos[7]['goal'] != home_goal or servos[7]['position'] != 0
    assert (tmp_path / 'drawing.png').is_file() and not (tmp_path / 'render.png').exists()

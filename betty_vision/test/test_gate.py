"""gate: N consecutive checks at least interval_s apart trigger one drawing."""
from betty_vision.gate import StreamGate
import pytest


def run(gate, events):
    """events: (t, face) for every frame; -> the times at which the gate triggered."""
    fired = []
    for t, found in events:
        if gate.due(t) and gate.update(t, found):
            fired.append(t)
    return fired


def test_three_checks_a_second_apart_trigger_once():
    gate = StreamGate(3, 1.0)
    frames = [(k / 30.0, True) for k in range(30 * 10)]     # 10 s of 30 Hz, face always
    assert run(gate, frames) == [pytest.approx(2.0, abs=1 / 30)]


def test_frames_between_checks_are_not_checks():
    gate = StreamGate(3, 1.0)
    assert gate.due(0.0)
    gate.update(0.0, True)
    assert not gate.due(0.5)
    with pytest.raises(ValueError, match='not due'):
        gate.update(0.5, True)
    assert gate.due(1.0)


def test_a_miss_resets_the_streak():
    gate = StreamGate(3, 1.0)
    events = [(0, True), (1, True), (2, False), (3, True), (4, True), (5, True)]
    assert run(gate, events) == [5]


def test_rearms_only_after_the_face_has_gone():
    gate = StreamGate(3, 1.0)
    events = [(t, True) for t in range(8)] + [(8, False)] + [(t, True) for t in range(9, 12)]
    assert run(gate, events) == [2, 11]


def test_parameters_are_honoured():
    gate = StreamGate(consecutive=2, interval_s=0.5)
    assert run(gate, [(0.0, True), (0.25, True), (0.5, True)]) == [0.5]
    gate = StreamGate(consecutive=1, interval_s=0.0)
    assert run(gate, [(0.0, True)]) == [0.0]


def test_reset_rearms():
    gate = StreamGate(1, 1.0)
    assert run(gate, [(0, True)]) == [0]
    gate.reset()
    assert run(gate, [(0.1, True)]) == [0.1]


@pytest.mark.parametrize('kwargs', [dict(consecutive=0), dict(consecutive=2.5),
                                    dict(interval_s=-1.0)])
def test_bad_parameters_are_rejected(kwargs):
    with pytest.raises(ValueError):
        StreamGate(**kwargs)

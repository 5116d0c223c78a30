"""diagnostics: statuses carry level, name, message and values as text."""
from builtin_interfaces.msg import Time

from betty_ros import diagnostics


def test_status_and_array():
    s = diagnostics.status('face_edge_node: input', diagnostics.WARN, 'no face found',
                           {'topic': '/betty/face_image', 'count': 3})
    assert s.level == diagnostics.WARN and s.message == 'no face found'
    assert [(kv.key, kv.value) for kv in s.values] == [('topic', '/betty/face_image'),
                                                       ('count', '3')]
    a = diagnostics.array(Time(sec=5), [s])
    assert a.header.stamp.sec == 5 and a.status[0].name == 'face_edge_node: input'
    assert diagnostics.LEVEL_NAMES[diagnostics.ERROR] == 'ERROR'


def test_values_are_written_one_way():
    assert diagnostics.format_value(True) == 'true' and diagnostics.format_value(False) == 'false'
    assert diagnostics.format_value(float('nan')) == '' == diagnostics.format_value(float('inf'))
    assert diagnostics.format_value(0.1 + 0.2) == '0.3' and diagnostics.format_value(7) == '7'
    assert diagnostics.format_value(70.52000000000001) == '70.52'
    s = diagnostics.status('x', 2, 'm', {'ok': True})
    assert s.level == diagnostics.ERROR and s.values[0].value == 'true'

"""diagnostics: statuses carry level, name, message and values as text."""
from builtin_interfaces.msg import Time

from betty_vision import diagnostics


def test_status_and_array():
    s = diagnostics.status('face_edge_node: input', diagnostics.WARN, 'no face found',
                           {'topic': '/betty/face_image', 'count': 3})
    assert s.level == diagnostics.WARN and s.message == 'no face found'
    assert [(kv.key, kv.value) for kv in s.values] == [('topic', '/betty/face_image'),
                                                       ('count', '3')]
    a = diagnostics.array(Time(sec=5), [s])
    assert a.header.stamp.sec == 5 and a.status[0].name == 'face_edge_node: input'
    assert diagnostics.LEVEL_NAMES[diagnostics.ERROR] == 'ERROR'

"""node_main.run: every node's process start-up and clean exit."""
import os
import textwrap

from betty_ros import testing

NODE_MODULE = textwrap.dedent('''
    import os
    from rclpy.node import Node
    from betty_ros import node_main

    class SpinProbe(Node):
        def __init__(self):
            super().__init__('spin_probe')
            print('before_init ran:', os.environ.get('BETTY_PROBE_MARK'), flush=True)

    def mark():
        os.environ['BETTY_PROBE_MARK'] = 'yes'

    if __name__ == '__main__':
        node_main.run(SpinProbe, before_init=mark)
''')


def test_a_node_exits_0_even_when_signalled_twice(tmp_path, monkeypatch, ros_context):
    (tmp_path / 'spin_probe_module.py').write_text(NODE_MODULE)
    monkeypatch.setenv('PYTHONPATH', os.pathsep.join(
        [str(tmp_path)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    code, seconds, out = testing.run_node_and_interrupt(ros_context, 'spin_probe_module',
                                                        'spin_probe', second_sigint_s=0.0)
    assert code == 0, out
    assert seconds < 5.0
    assert 'before_init ran: yes' in out, out
    assert 'Traceback' not in out

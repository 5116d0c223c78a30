"""node_main.run: every node's process start-up and clean exit."""
import os
import subprocess
import sys
import textwrap

import pytest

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


CALLBACK_MODULE = textwrap.dedent('''
    import sys
    from rclpy.node import Node
    from std_msgs.msg import String
    from betty_ros import node_main

    class ShutDownInCallback(Node):
        """The state a SIGINT leaves in the middle of a callback: the context shut down,
        then the callback's publish (RCLError: the publisher's context is invalid)."""
        def __init__(self):
            super().__init__('shut_down_in_callback')
            self.pub = self.create_publisher(String, 'probe', 10)
            self.create_timer(0.05, self._tick)

        def _tick(self):
            if sys.argv[1] == 'signal':
                self.context.shutdown()
            else:
                raise RuntimeError('the node itself failed')
            self.pub.publish(String(data='after the shutdown'))

    if __name__ == '__main__':
        node_main.run(ShutDownInCallback)
''')


@pytest.mark.parametrize('case, code', [('signal', 0), ('failure', 1)])
def test_an_error_after_the_shutdown_is_a_clean_exit_and_a_failure_is_not(tmp_path, case,
                                                                         code):
    (tmp_path / 'callback_probe.py').write_text(CALLBACK_MODULE)
    result = subprocess.run([sys.executable, str(tmp_path / 'callback_probe.py'), case],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == code, result.stderr[-2000:]
    assert ('Traceback' in result.stderr) == (code != 0), result.stderr[-2000:]

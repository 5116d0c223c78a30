"""spin.run: every betty_vision node's process start-up and clean exit."""
import os
import textwrap

NODE_MODULE = textwrap.dedent('''
    import os
    from rclpy.node import Node
    from betty_vision import spin

    class SpinProbe(Node):
        def __init__(self):
            super().__init__('spin_probe')
            print('profile', os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE'), flush=True)

    if __name__ == '__main__':
        spin.run(SpinProbe)
''')


def test_a_node_run_by_spin_exits_0_even_when_signalled_twice(tmp_path, monkeypatch,
                                                              interrupt_node):
    (tmp_path / 'spin_probe_module.py').write_text(NODE_MODULE)
    monkeypatch.setenv('PYTHONPATH', os.pathsep.join(
        [str(tmp_path)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    monkeypatch.delenv('FASTRTPS_DEFAULT_PROFILES_FILE', raising=False)
    code, seconds, out = interrupt_node('spin_probe_module', 'spin_probe', second_sigint_s=0.0)
    assert code == 0, out
    assert seconds < 5.0
    assert 'fastdds_large_images.xml' in out, out       # the large-image profile was set
    assert 'Traceback' not in out

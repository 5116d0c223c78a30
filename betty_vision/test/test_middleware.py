"""middleware: the large-image Fast DDS profile is found and set only when appropriate."""
import xml.etree.ElementTree as ET

from betty_vision import middleware


def test_profile_exists_with_a_large_shared_memory_segment():
    root = ET.parse(middleware.profile_path()).getroot()
    sizes = [int(e.text) for e in root.iter() if e.tag.endswith('segment_size')]
    assert sizes and min(sizes) >= 4 * 640 * 480 * 3


def test_sets_the_profile_when_unset():
    env = {}
    assert middleware.configure_large_images(env) == str(middleware.profile_path())
    assert env[middleware.PROFILE_ENV] == str(middleware.profile_path())


def test_keeps_a_profile_already_set_and_ignores_other_rmws():
    env = {middleware.PROFILE_ENV: '/etc/mine.xml'}
    assert middleware.configure_large_images(env) == '/etc/mine.xml'
    env = {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}
    assert middleware.configure_large_images(env) is None and middleware.PROFILE_ENV not in env

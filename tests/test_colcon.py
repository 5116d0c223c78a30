"""`colcon build` builds every betty_* package, as on a ROS 2 Jazzy machine.

The install tree is then used the ROS way: nodes are found under lib/<package>/ and the
robot model is found through the ament index, without the source tree.
"""
import os
import pathlib
import re
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent.name for p in REPO.glob('betty_*/package.xml'))


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    base = tmp_path_factory.mktemp('colcon')
    colcon = pathlib.Path(sys.executable).with_name('colcon')
    result = subprocess.run(
        [str(colcon), '--log-base', str(base / 'log'), 'build',
         '--base-paths', *[str(REPO / p) for p in PACKAGES],
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install'),
         '--event-handlers', 'console_direct-'],
        cwd=base, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    finished = set(re.findall(r'Finished <<< (\w+)', result.stdout))
    assert finished == set(PACKAGES), result.stdout
    return base / 'install'


def test_all_seven_packages_are_ament_python():
    assert PACKAGES == ['betty_bridge', 'betty_bringup', 'betty_description',
                        'betty_kinematics', 'betty_ros', 'betty_sim', 'betty_vision']
    for package in PACKAGES:
        xml = (REPO / package / 'package.xml').read_text()
        assert '<package format="3">' in xml
        assert '<build_type>ament_python</build_type>' in xml
        assert (REPO / package / 'resource' / package).is_file()


@pytest.mark.parametrize('package', PACKAGES)
def test_every_console_script_is_installed_where_ros2_run_looks(install, package):
    scripts = re.findall(r"'(\w+) = [\w.]+:main'", (REPO / package / 'setup.py').read_text())
    for name in scripts:
        assert (install / package / 'lib' / package / name).is_file(), (package, name)
    marker = install / package / 'share' / 'ament_index' / 'resource_index' / 'packages'
    assert (marker / package).is_file()


def test_installed_model_is_found_through_the_ament_index(install):
    site = [str(p) for p in install.glob('*/lib/python3*/site-packages')]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(site),
               AMENT_PREFIX_PATH=os.pathsep.join(str(install / p) for p in PACKAGES))
    code = ('import betty_description, pathlib; '
            'm = betty_description.load(); print(m.path); '
            'assert "site-packages" in betty_description.__file__')
    result = subprocess.run([sys.executable, '-P', '-c', code], env=env, cwd=install,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert str(install / 'betty_description' / 'share') in result.stdout


# import name -> the package.xml key a ROS install resolves it with (rosdep keys for Python
# libraries); mujoco and face_recognition_models have no rosdep key and come from pip
# (requirements.txt).
ROSDEP_KEYS = {'cv2': 'python3-opencv', 'numpy': 'python3-numpy', 'yaml': 'python3-yaml',
               'serial': 'python3-serial', 'scipy': 'python3-scipy',
               'skimage': 'python3-skimage', 'matplotlib': 'python3-matplotlib',
               'dlib': 'python3-dlib'}
ROS_PACKAGES = re.compile(r'^(rclpy|\w+_msgs|std_srvs|rcl_interfaces|builtin_interfaces|'
                          r'ament_index_python|launch|launch_ros|betty_\w+)$')


@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_declares_what_the_code_imports(package):
    xml = (REPO / package / 'package.xml').read_text()
    declared = set(re.findall(r'<(?:exec_)?depend>([^<]+)</', xml))
    needed = set()
    sources = [*(REPO / package / package).rglob('*.py'), *(REPO / package).glob('launch/*.py')]
    for source in sources:
        for name in re.findall(r'^\s*(?:from|import) (\w+)', source.read_text(), re.M):
            if name in ROSDEP_KEYS:
                needed.add(ROSDEP_KEYS[name])
            elif ROS_PACKAGES.match(name) and name != package:
                needed.add(name)
    assert needed <= declared, f'{package}/package.xml lacks {sorted(needed - declared)}'

import os

from setuptools import find_packages
from setuptools import setup

package_name = 'betty_bringup'


def data_tree(folder):
    """(install dir, [files]) pairs for every file under folder, for share/<package>."""
    pairs = []
    for root, _, files in os.walk(folder):
        if files:
            pairs.append((os.path.join('share', package_name, root),
                          [os.path.join(root, f) for f in files]))
    return pairs


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        *data_tree('launch'),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Betty maintainers',
    maintainer_email='betty@example.org',
    description='Launch files and the betty command line (the main job)',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'betty = betty_bringup.cli:main',
            'recorder_node = betty_bringup.recorder_node:main',
            'live_view_node = betty_bringup.live_view_node:main',
        ],
    },
)

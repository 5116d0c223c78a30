from setuptools import find_packages
from setuptools import setup

package_name = 'betty_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Betty maintainers',
    maintainer_email='betty@example.org',
    description='rclpy plumbing shared by the Betty nodes: node main, diagnostics, '
                'parameters, message helpers, the node test rig',
    license='Apache-2.0',
)

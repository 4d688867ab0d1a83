"""Build script of the alqg_ros ament_python package."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'alqg_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob('config/*.yaml') + glob('config/*.json'))),
        ('share/' + PACKAGE + '/config/sweeps', sorted(glob('config/sweeps/*.yaml'))),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest', 'hypothesis', 'control', 'rosbags']},
    zip_safe=True,
    maintainer='alqg_ros maintainers',
    maintainer_email='maintainers@alqg-ros.invalid',
    description='Indirect adaptive LQG control of a differential-drive robot, in ROS 2 Jazzy.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant = alqg_ros.ros.plant_node:main',
            'controller = alqg_ros.ros.controller_node:main',
            'reference = alqg_ros.ros.reference_node:main',
            'recorder = alqg_ros.ros.recorder_node:main',
            'alqg = alqg_ros.cli.main:main',
        ],
    },
)

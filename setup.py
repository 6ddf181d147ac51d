"""ament_python package sdbm_ros (colcon build, or pip install -e '.[ros,test]')."""

from glob import glob
import os
import sys

from setuptools import find_packages, setup

package_name = 'sdbm_ros'

# one executable per node (``ros2 run sdbm_ros <node>``) plus the ``sdbm`` command
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from sdbm_ros.nodes import EXECUTABLES  # noqa: E402, I100 - a plain dict, imports nothing

setup(
    name=package_name,
    version='0.15.4',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (
            'share/' + package_name + '/config',
            sorted(glob('config/*.yaml') + glob('config/*.xml')),
        ),
        ('share/' + package_name + '/config/scenarios', sorted(glob('config/scenarios/*.yaml'))),
        ('share/' + package_name + '/config/tracks', sorted(glob('config/tracks/*.yaml'))),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.py'))),
    ],
    python_requires='>=3.10',
    install_requires=[
        'setuptools',
        'numpy',
        'scipy',
        'PyYAML',
        'matplotlib',
        'rosbags>=0.11',
        'mcap>=1.1',
        'mcap-ros2-support>=0.5',
    ],
    extras_require={
        # on a ROS machine these come from the distribution; on plain Python from PyPI
        'ros': [
            'ros-rclpy',
            'ros-std-msgs',
            'ros-geometry-msgs',
            'ros-diagnostic-msgs',
            'ros-rmw-fastrtps-cpp',
        ],
        'test': [
            'pytest',
            # make test runs the tests that need no quiet machine on both cores
            'pytest-xdist>=3.5,<4',
            'colcon-core',
            'colcon-python-setup-py',
            'colcon-ros',
            'ros-ament-package',
            'colcon-library-path',
            'colcon-package-information',
            # the linters a ROS package carries (ament's rules: 99 columns, single quotes,
            # google import order, pep257 docstrings) and a type check of the core
            'ros-ament-flake8',
            'ros-ament-pep257',
            'flake8',
            'flake8-builtins',
            'flake8-comprehensions',
            'flake8-docstrings',
            'flake8-import-order',
            'flake8-quotes',
            # pinned to a minor release: mypy 2.5.0 (2026-12) found errors 1.x let pass, and a
            # clean clone's CI took it the day it came out
            'mypy~=2.5.0',
        ],
        # make bench: the profiler of bench/cpu_profile.py
        'bench': ['py-spy'],
        # sdbm sweep --n: the result table (parquet) and the distributed engine (dask)
        'sweep': ['pyarrow', 'dask[distributed]', 'numba'],
    },
    zip_safe=True,
    maintainer='Sdbmros maintainers',
    maintainer_email='maintainers@users.noreply.sdbmros.example',
    description='Wheelslide and wheelskid protection for a single-wheel drive and brake module '
                '(SDBM).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': ['sdbm = sdbm_ros.tools.cli:main']
        + [f'{n} = {m}' for n, m in sorted(EXECUTABLES.items())],
    },
)

# Copyright 2026 cdpc_ros maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Setup of the cdpc_ros ament_python package; the version is read from package.xml."""

from glob import glob
import os
import re

from setuptools import find_packages, setup

package_name = 'cdpc_ros'
here = os.path.dirname(os.path.abspath(__file__))
with open(os.path.join(here, 'package.xml'), encoding='utf-8') as f:
    version = re.search(r'<version>([^<]+)</version>', f.read()).group(1)

setup(
    name=package_name,
    version=version,
    packages=find_packages(exclude=['test', 'test.*', 'bench', 'cdpc_interfaces']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + package_name + '/config/eds', glob('config/eds/*.eds')),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        ('share/' + package_name + '/rviz', glob('rviz/*.rviz')),
        ('share/' + package_name + '/foxglove', glob('foxglove/*.json')),
    ],
    install_requires=['setuptools'],
    extras_require={'live': ['foxglove-sdk']},
    zip_safe=True,
    maintainer='cdpc_ros maintainers',
    maintainer_email='maintainers@cdpc-ros.org',
    description='ROS 2 nodes for a planar cable-driven parallel crane.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'statics_node = cdpc_ros.statics.node:main',
            'kinematics_node = cdpc_ros.kinematics.node:main',
            'motor_bridge_node = cdpc_ros.motor_bridge.node:main',
            'simulated_crane = cdpc_ros.sim.process:main',
            'bag_recorder = cdpc_ros.client.recorder:main',
            'cdpc_plot = cdpc_ros.client.plots:plot_main',
            'cdpc_workspace = cdpc_ros.client.plots:workspace_main',
            'calibrate = cdpc_ros.client.calibrate:main',
            'cdpc_live = cdpc_ros.client.live:main',
        ],
    },
)

from glob import glob

from setuptools import find_packages, setup

package_name = 'spindle_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.json')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='spindle_sim developers',
    maintainer_email='dev@spindle.sim',
    description='Motorized-spindle rotor-bearing vibration simulator with bearing-fit models',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'spindle-sim = spindle_sim.cli:main',
            'spindle_node = spindle_sim.ros.entry:node',
            'spindle_replay = spindle_sim.ros.entry:replay',
        ],
    },
)

"""Start the spindle_sim node with the packaged parameters and the operating point as arguments.

    ros2 launch spindle_sim spindle_sim.launch.py speed_rpm:=12000.0 clearance_um:=6.0 \
        interference_um:=10.0 record_path:=out/recordings/

The params file ``share/spindle_sim/config/spindle_sim.yaml`` is loaded first; the four launch
arguments are passed after it, so they override its values. Their defaults are that file's
values (test/test_launch.py keeps the two equal). The doubles stay doubles whatever is typed
(``speed_rpm:=12000`` arrives as 12000.0, not as an integer the node would refuse); an empty
``record_path`` (the default) records nothing.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    params_file = os.path.join(get_package_share_directory('spindle_sim'), 'config',
                               'spindle_sim.yaml')
    return LaunchDescription([
        DeclareLaunchArgument(
            'speed_rpm', default_value='6000.0',
            description='spindle speed, rpm, 0 to 24000'),
        DeclareLaunchArgument(
            'clearance_um', default_value='4.0',
            description='outer-ring to pedestal-bore clearance fit C_0, um, 0 to 30'),
        DeclareLaunchArgument(
            'interference_um', default_value='2.0',
            description='inner-ring to shaft interference fit Delta I, um, 0 to 30'),
        DeclareLaunchArgument(
            'record_path', default_value='',
            description='MCAP recording of every published topic: a .mcap file, or a folder '
                        'for time-stamped files; empty = no recording'),
        Node(
            package='spindle_sim', executable='spindle_node', name='spindle_sim',
            output='screen', emulate_tty=True,
            # the params file first: the launch arguments after it override its values
            parameters=[params_file, {
                'speed_rpm': ParameterValue(LaunchConfiguration('speed_rpm'), value_type=float),
                'clearance_um': ParameterValue(LaunchConfiguration('clearance_um'),
                                               value_type=float),
                'interference_um': ParameterValue(LaunchConfiguration('interference_um'),
                                                  value_type=float),
                'record_path': ParameterValue(LaunchConfiguration('record_path'),
                                              value_type=str),
            }]),
    ])

"""Start the spindle_sim node with a params file; the operating point, namespace, rotor model and
log level as launch arguments.

    ros2 launch spindle_sim spindle_sim.launch.py speed_rpm:=12000.0 clearance_um:=6.0 \
        interference_um:=10.0 record_path:=out/recordings/
    ros2 launch spindle_sim spindle_sim.launch.py params_file:=my_params.yaml namespace:=rig1

``params_file`` (default: the packaged ``share/spindle_sim/config/spindle_sim.yaml``) is loaded
first. A launch argument left unset is not passed at all, so the params file's value stands;
one that is given is passed after the file and overrides it. The doubles stay doubles whatever
is typed (``speed_rpm:=12000`` arrives as 12000.0, not as an integer the node would refuse).
``log_level`` (debug, info, warn, error, fatal) goes to the node as ``--log-level``.

What the node gets is :func:`node_settings`, plain Python (no ``launch`` import), so that a test
checks it where the ``launch`` packages are not installed.
"""

import os

# (name, type, description); every default is '' = not set
ARGUMENTS = (
    ('params_file', str, 'parameters YAML (ros__parameters); default: the packaged '
                         'share/spindle_sim/config/spindle_sim.yaml'),
    ('namespace', str, 'ROS namespace of the node and its relative topics; default: none'),
    ('log_level', str, "the node's log level: debug, info, warn, error, fatal; default: info"),
    ('speed_rpm', float, "spindle speed, rpm, 0 to 24000; default: the params file's"),
    ('clearance_um', float, 'outer-ring to pedestal-bore clearance fit C_0, um, 0 to 30; '
                            "default: the params file's"),
    ('interference_um', float, 'inner-ring to shaft interference fit Delta I, um, 0 to 30; '
                               "default: the params file's"),
    ('rotor_model', str, "flexible (FE shaft, probe at the shaft end) or lumped (the paper's "
                         "6-DOF rotor); default: the params file's"),
    ('record_path', str, 'MCAP recording of every published topic: a .mcap file, or a folder '
                         "for time-stamped files; default: the params file's (none)"),
)
PARAMETERS = ('speed_rpm', 'clearance_um', 'interference_um', 'rotor_model', 'record_path')
LOG_LEVELS = ('debug', 'info', 'warn', 'error', 'fatal')


def node_settings(given: dict, default_params_file: str) -> dict:
    """The Node action's ``parameters``, ``namespace`` and ``ros_arguments`` for the launch
    arguments ``given`` ({name: text}; '' or absent = not set). ValueError names a bad one."""
    types = {name: kind for name, kind, _ in ARGUMENTS}
    unknown = set(given) - set(types)
    if unknown:
        raise ValueError(f'unknown launch arguments: {", ".join(sorted(unknown))}')
    overrides = {}
    for name in PARAMETERS:
        text = str(given.get(name, '')).strip()
        if not text:
            continue
        try:
            overrides[name] = types[name](text)
        except ValueError:
            raise ValueError(f'{name}:={text!r} is not a number') from None
    parameters = [str(given.get('params_file') or default_params_file)]
    if overrides:
        parameters.append(overrides)
    level = str(given.get('log_level', '')).strip().lower()
    if level and level not in LOG_LEVELS:
        raise ValueError(f'log_level:={level!r}: allowed {", ".join(LOG_LEVELS)}')
    return {'parameters': parameters, 'namespace': str(given.get('namespace', '')).strip(),
            'ros_arguments': ['--log-level', level] if level else []}


def generate_launch_description():
    from ament_index_python.packages import get_package_share_directory
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    default_file = os.path.join(get_package_share_directory('spindle_sim'), 'config',
                                'spindle_sim.yaml')

    def node(context):
        given = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
        return [Node(package='spindle_sim', executable='spindle_node', name='spindle_sim',
                     output='screen', emulate_tty=True, **node_settings(given, default_file))]

    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value='', description=text)
         for name, _, text in ARGUMENTS] + [OpaqueFunction(function=node)])

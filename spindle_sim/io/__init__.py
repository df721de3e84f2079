"""The I/O layer: rosbag2-style MCAP recording, reading, recovery, measured-data import.

No ROS runtime needed (rclpy is never imported here): the maintained libraries (rosbags, mcap)
do the encoding and the record reading and writing; each module's docstring says what it adds.

=============================  ==========================================================
module                         responsibility
=============================  ==========================================================
``io.msgdefs``                 ``ros2msg`` schema text and ``RIHS01`` type hash, as rosbag2
``io.cdr``                     message dataclasses; CDR by rosbags' typestore
``io.mcap_writer``             ``BagWriter``: rosbag2 (Jazzy) MCAP on ``mcap``'s writer
``io.mcap_reader``             ``iter_messages``/``BagReader`` on ``mcap``'s readers
``io.recover``                 ``recover``: cut or damaged MCAP -> complete, indexed MCAP
``io.csv_import``              recorder CSV (HIOKI MR8847 ...) and MCAP measured data
=============================  ==========================================================
"""

import sys
import types

# Each name is imported from its module on first use (PEP 562), so that importing one module of
# the package (``io.columns`` for ``simulate --data``) loads neither rosbags nor mcap.
_SOURCES = {
    'cdr': ('Clock', 'DiagnosticArray', 'DiagnosticStatus', 'Float64MultiArray', 'Header',
            'KeyValue', 'MultiArrayDimension', 'MultiArrayLayout', 'PointCloud2', 'PointField',
            'Time', 'Vector3', 'Vector3Stamped', 'cloud_arrays', 'decode', 'displacement_cloud',
            'encode', 'spectrum_array'),
    'csv_import': ('MeasuredDataWarning', 'MeasuredSeries', 'import_csv', 'import_mcap'),
    'mcap_reader': ('BagReader', 'McapFormatError', 'ReadStatus', 'TruncatedMcapWarning',
                    'iter_messages'),
    'mcap_writer': ('QOS_CLOCK', 'QOS_DEFAULT', 'QOS_LATCHED', 'QOS_SENSOR_DATA', 'BagWriter',
                    'QosProfile', 'RecordingError'),
    'msgdefs': ('MessageDefinitionError', 'message_definition', 'type_hash'),
    'recover': ('RecoverResult', 'recover'),
}
_MODULE_OF = {name: mod for mod, names in _SOURCES.items() for name in names}


def __getattr__(name):
    mod = _MODULE_OF.get(name)
    if mod is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    import importlib
    value = getattr(importlib.import_module(f'.{mod}', __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_MODULE_OF))


class _Package(types.ModuleType):
    """``io.recover`` is the function, as when this package imported it eagerly: the import
    system binding the submodule of the same name (on its first import) keeps the function."""

    def __setattr__(self, name, value):
        if name == 'recover' and isinstance(value, types.ModuleType):
            value = value.recover
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


__all__ = [
    'QOS_CLOCK', 'QOS_DEFAULT', 'QOS_LATCHED', 'QOS_SENSOR_DATA', 'BagReader', 'BagWriter',
    'Clock', 'DiagnosticArray', 'DiagnosticStatus', 'Float64MultiArray', 'Header', 'KeyValue',
    'McapFormatError', 'MeasuredDataWarning', 'MeasuredSeries', 'MessageDefinitionError',
    'MultiArrayDimension', 'MultiArrayLayout', 'PointCloud2', 'PointField', 'QosProfile',
    'ReadStatus', 'RecordingError', 'RecoverResult', 'Time', 'TruncatedMcapWarning', 'Vector3',
    'Vector3Stamped', 'cloud_arrays', 'decode', 'displacement_cloud', 'encode', 'import_csv',
    'import_mcap', 'iter_messages', 'message_definition', 'recover',
    'spectrum_array', 'type_hash',
]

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

from .cdr import (Clock, DiagnosticArray, DiagnosticStatus, Float64MultiArray, Header,
                  KeyValue, MultiArrayDimension, MultiArrayLayout, PointCloud2, PointField,
                  Time, Vector3, Vector3Stamped, cloud_arrays, decode, displacement_cloud,
                  encode, spectrum_array)
from .csv_import import MeasuredDataWarning, MeasuredSeries, import_csv, import_mcap
from .mcap_reader import (BagReader, McapFormatError, ReadStatus, TruncatedMcapWarning,
                          iter_messages)
from .mcap_writer import (QOS_CLOCK, QOS_DEFAULT, QOS_LATCHED, QOS_SENSOR_DATA, BagWriter,
                          QosProfile, RecordingError)
from .msgdefs import MessageDefinitionError, message_definition, type_hash
from .recover import RecoverResult, recover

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

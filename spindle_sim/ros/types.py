"""rclpy classes for the names in the interface table and in recordings."""

from __future__ import annotations

import importlib

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def message_class(type_name: str):
    """'sensor_msgs/msg/PointCloud2' (or 'sensor_msgs/PointCloud2') -> the rclpy class."""
    parts = type_name.split('/')
    pkg, name = parts[0], parts[-1]
    try:
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError):
        raise ValueError(f'message type {type_name!r} is not installed here') from None


def qos_profile(depth: int, reliability: str = 'reliable',
                durability: str = 'volatile') -> QoSProfile:
    """Keep-last QoS from the words of the interface table and of rosbag2's metadata."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=int(depth),
        reliability=(ReliabilityPolicy.BEST_EFFORT if reliability == 'best_effort'
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if durability == 'transient_local'
                    else DurabilityPolicy.VOLATILE))


__all__ = ['message_class', 'qos_profile']

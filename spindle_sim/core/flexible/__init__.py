"""Flexible rotor: FE Timoshenko shaft, rigid disks, bearings at their stations."""

"""ROS 2 message definitions as rosbag2 (Jazzy) stores them in MCAP, read from the ament prefix.

``message_definition('sensor_msgs/msg/PointCloud2')`` gives the ``ros2msg`` schema text the way
rosbag2's ``LocalMessageDefinitionSource::get_full_text`` builds it: the root ``.msg`` file
verbatim, then for every dependency, depth first and once each, ``"\\n" + "=" * 80 + "\\nMSG: "``
+ the dependency's name as written in the ``.msg`` text (``std_msgs/Header``, no ``/msg/``) +
``"\\n"`` + its ``.msg`` text. The dependencies of one file are the field types found by
rosbag2's regular expression, minus primitives, made ``pkg/Type`` with the file's package when
unqualified, and visited in sorted (``std::set``) order. ``type_hash`` gives the ``RIHS01_`` hash
that the ``.json`` file beside the ``.msg`` file carries (``topic_type_hash`` in the channel).

Kept because the libraries do not build it: rosbags and mcap-ros2-support hold the definitions
without their comments, rosbag2 stores the ``.msg`` files verbatim. The hash is the ``.json``
file's; a test checks it against rosbags' ``hash_rihs01``.

Files come from ``<prefix>/share/<pkg>/msg/<Type>.msg`` for each ``$AMENT_PREFIX_PATH`` entry,
else ``sys.prefix`` (the venv of the ROS wheels is an ament prefix). No ROS runtime is needed.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

__all__ = [
    'SEPARATOR', 'MessageDefinitionError', 'ament_prefixes', 'definition_file',
    'message_definition', 'message_dependencies', 'normalize_type', 'type_hash',
]

SEPARATOR = '=' * 80

# rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+', re.ASCII)
_PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'})
_ROS_NAME = '[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_NAME = re.compile(rf'^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$')
_MAX_DEPTH = 50


class MessageDefinitionError(LookupError):
    """A message type could not be found or understood in the ament prefixes."""


def ament_prefixes() -> tuple[str, ...]:
    """The ament prefixes searched: ``$AMENT_PREFIX_PATH`` entries, else ``sys.prefix``."""
    env = os.environ.get('AMENT_PREFIX_PATH', '')
    prefixes = tuple(p for p in env.split(os.pathsep) if p)
    return prefixes or (sys.prefix,)


def _split(type_name: str) -> tuple[str, str, str]:
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise MessageDefinitionError(
            f'message type name {type_name!r} is not of the form pkg/msg/Type or pkg/Type')
    return m.group(1), m.group(2) or 'msg', m.group(3)


def normalize_type(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``."""
    pkg, ns, name = _split(type_name)
    return f'{pkg}/{ns}/{name}'


def definition_file(type_name: str, ext: str = '.msg',
                    prefixes: tuple[str, ...] | None = None) -> Path:
    """Path of ``<prefix>/share/<pkg>/<ns>/<Type><ext>`` in the first prefix that has it."""
    pkg, ns, name = _split(type_name)
    searched = []
    for prefix in prefixes or ament_prefixes():
        path = Path(prefix) / 'share' / pkg / ns / f'{name}{ext}'
        if path.is_file():
            return path
        searched.append(str(path))
    raise MessageDefinitionError(
        f'no {ext} file for {type_name!r}; looked in: {", ".join(searched)} '
        '(set AMENT_PREFIX_PATH to the prefix holding share/<pkg>/msg)')


def message_dependencies(text: str, package: str) -> list[str]:
    """Dependencies of one ``.msg`` text in rosbag2's order (sorted, ``pkg/Type`` names)."""
    deps = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if '/' in t else f'{package}/{t}')
    return sorted(deps)


@functools.lru_cache(maxsize=256)
def _read_msg(type_name: str, prefixes: tuple[str, ...]) -> str:
    path = definition_file(type_name, '.msg', prefixes)
    # rosbag2 reads the bytes verbatim; newline='' keeps CR/LF exactly as in the file.
    with open(path, encoding='utf-8', newline='') as f:
        return f.read()


@functools.lru_cache(maxsize=128)
def _full_text(type_name: str, prefixes: tuple[str, ...]) -> str:
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise MessageDefinitionError(
                f'reached max recursion depth resolving definition of {type_name}')
        text = _read_msg(name, prefixes)
        out = [text]
        for dep in message_dependencies(text, _split(name)[0]):
            if dep not in seen:
                seen.add(dep)
                out.append(f'\n{SEPARATOR}\nMSG: {dep}\n')
                out.append(append(dep, depth - 1))
        return ''.join(out)

    return append(type_name, _MAX_DEPTH)


def message_definition(type_name: str, prefixes: tuple[str, ...] | None = None) -> str:
    """The ``ros2msg`` schema text rosbag2 would store for ``type_name``."""
    _split(type_name)
    return _full_text(type_name, tuple(prefixes) if prefixes else ament_prefixes())


@functools.lru_cache(maxsize=128)
def _hash(type_name: str, prefixes: tuple[str, ...]) -> str:
    full = normalize_type(type_name)
    path = definition_file(full, '.json', prefixes)
    try:
        with open(path, encoding='utf-8') as f:
            doc = json.load(f)
        for entry in doc['type_hashes']:
            if entry['type_name'] == full:
                return str(entry['hash_string'])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise MessageDefinitionError(f'{path}: cannot read the type hash: {exc}') from exc
    raise MessageDefinitionError(f'{path}: no type hash for {full}')


def type_hash(type_name: str, prefixes: tuple[str, ...] | None = None) -> str:
    """The ``RIHS01_<sha256>`` type hash of ``type_name`` from its ``.json`` file."""
    return _hash(type_name, tuple(prefixes) if prefixes else ament_prefixes())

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


def _split(type_name: str) -> tuple[str, str, str]:
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise MessageDefinitionError(
            f'message type name {type_name!r} is not of the form pkg/msg/Type or pkg/Type')
    return m.group(1), m.group(2) or 'msg', m.group(3)


def normalize_type(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``."""
    return '/'.join(_split(type_name))


def _prefixes(given: tuple[str, ...] | None) -> tuple[str, ...]:
    """``given``, else the ``$AMENT_PREFIX_PATH`` entries, else ``sys.prefix``."""
    env = tuple(p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p)
    return tuple(given or ()) or env or (sys.prefix,)


def _file(type_name: str, ext: str, prefixes: tuple[str, ...]) -> Path:
    """``<prefix>/share/<pkg>/<ns>/<Type><ext>`` in the first prefix that has it."""
    pkg, ns, name = _split(type_name)
    paths = [Path(p) / 'share' / pkg / ns / f'{name}{ext}' for p in prefixes]
    found = next((p for p in paths if p.is_file()), None)
    if found is None:
        raise MessageDefinitionError(
            f'no {ext} file for {type_name!r}; looked in: {", ".join(map(str, paths))} '
            '(set AMENT_PREFIX_PATH to the prefix holding share/<pkg>/msg)')
    return found


@functools.lru_cache(maxsize=256)
def _read_msg(type_name: str, prefixes: tuple[str, ...]) -> tuple[str, list[str]]:
    """The ``.msg`` text verbatim and its dependencies in rosbag2's order (sorted)."""
    # rosbag2 reads the bytes verbatim; newline='' keeps CR/LF exactly as in the file.
    with open(_file(type_name, '.msg', prefixes), encoding='utf-8', newline='') as f:
        text = f.read()
    pkg = _split(type_name)[0]
    deps = {t if '/' in t else f'{pkg}/{t}' for t in _MSG_FIELD_TYPE.findall(text)
            if t not in _PRIMITIVES}
    return text, sorted(deps)


def message_definition(type_name: str, prefixes: tuple[str, ...] | None = None) -> str:
    """The ``ros2msg`` schema text rosbag2 would store for ``type_name``."""
    _split(type_name)
    prefixes = _prefixes(prefixes)
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise MessageDefinitionError(
                f'reached max recursion depth resolving definition of {type_name}')
        text, deps = _read_msg(name, prefixes)
        out = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                out += [f'\n{SEPARATOR}\nMSG: {dep}\n', append(dep, depth - 1)]
        return ''.join(out)
    return append(type_name, _MAX_DEPTH)


def type_hash(type_name: str, prefixes: tuple[str, ...] | None = None) -> str:
    """The ``RIHS01_<sha256>`` type hash of ``type_name`` from its ``.json`` file."""
    full = normalize_type(type_name)
    path = _file(full, '.json', _prefixes(prefixes))
    try:
        with open(path, encoding='utf-8') as f:
            hashes = {e['type_name']: e['hash_string'] for e in json.load(f)['type_hashes']}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise MessageDefinitionError(f'{path}: cannot read the type hash: {exc}') from exc
    if full not in hashes:
        raise MessageDefinitionError(f'{path}: no type hash for {full}')
    return str(hashes[full])

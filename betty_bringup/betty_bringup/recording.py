"""Recordings of a run as rosbag2 writes them: MCAP, ROS 2 CDR messages. Pure: no rclpy.

rosbag2's MCAP storage (the default of `ros2 bag record` since Iron) writes one schema per
message type, encoding `ros2msg`, whose data is the type's .msg text followed by the text of
every type it uses, each after a line of 80 '=' and `MSG: pkg/Type`; one channel per topic,
message encoding `cdr`; each message's CDR bytes as published, log time = receive time [ns].
`MsgDefinitions` builds those texts from the .msg files the ROS packages install
(<prefix>/share/<pkg>/msg/<Type>.msg), `Recorder` writes the file, `RateLimit` keeps
camera-size images to a bounded rate. The recorder node (recorder_node.py) feeds them.
"""
from __future__ import annotations

import os
import pathlib
import re
import sys

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
SEPARATOR = '=' * 80
_CONSTANT = re.compile(r'^\s*\S+\s+\w+\s*=')   # TYPE NAME=VALUE (or NAME = VALUE)
PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
              'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


class DefinitionError(LookupError):
    """A message type whose .msg file is not installed."""


def _share_dirs() -> list:
    dirs = [pathlib.Path(p) / 'share' for p in
            os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    dirs.append(pathlib.Path(sys.prefix) / 'share')
    return dirs


class MsgDefinitions:
    """'pkg/msg/Type' -> the rosbag2 schema text of the type (cached)."""

    def __init__(self, share_dirs=None):
        self.share_dirs = [pathlib.Path(d) for d in (share_dirs or _share_dirs())]
        self._cache = {}

    def msg_text(self, type_name: str) -> str:
        """The .msg file of 'pkg/msg/Type' (or 'pkg/Type')."""
        pkg, _, name = _split(type_name)
        for share in self.share_dirs:
            path = share / pkg / 'msg' / f'{name}.msg'
            if path.is_file():
                return path.read_text()
        raise DefinitionError(f'no {pkg}/msg/{name}.msg under {[str(d) for d in self.share_dirs]}')

    def schema(self, type_name: str) -> str:
        """The type's text, then each type it uses (depth first, once each)."""
        if type_name in self._cache:
            return self._cache[type_name]
        pkg, _, _ = _split(type_name)
        main = self.msg_text(type_name)
        parts, seen, todo = [main.rstrip('\n')], {_canonical(type_name)}, _uses(main, pkg)
        while todo:
            dep = todo.pop(0)
            if dep in seen:
                continue
            seen.add(dep)
            text = self.msg_text(dep)
            parts.append(f'{SEPARATOR}\nMSG: {dep}\n{text.rstrip(chr(10))}')
            todo = _uses(text, dep.split('/')[0]) + todo
        self._cache[type_name] = '\n'.join(parts) + '\n'
        return self._cache[type_name]


def _split(type_name: str) -> tuple:
    parts = type_name.split('/')
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    if len(parts) == 2:
        return parts[0], 'msg', parts[1]
    raise DefinitionError(f'not a message type name: {type_name!r}')


def _canonical(type_name: str) -> str:
    pkg, _, name = _split(type_name)
    return f'{pkg}/{name}'


def _uses(text: str, pkg: str) -> list:
    """The complex field types of a .msg text, as 'pkg/Type' (Header is std_msgs')."""
    out = []
    for line in text.splitlines():
        line = line.split('#', 1)[0]
        tokens = line.split()
        if len(tokens) < 2 or _CONSTANT.match(line):
            continue                                    # blank, comment or a constant
        base = re.sub(r'(<=\d+)?(\[[^\]]*\])?$', '', tokens[0])
        if base in PRIMITIVES:
            continue
        if base == 'Header':
            dep = 'std_msgs/Header'
        elif '/' in base:
            dep = _canonical(base)
        else:
            dep = f'{pkg}/{base}'
        if dep not in out:
            out.append(dep)
    return out


class RateLimit:
    """At most one message per `period_s` per topic (period 0: every message). The last
    message a topic had dropped is held (`item`), so that a recording can end with it: the
    final sheet of a drawing must not be lost to the rate limit (`held`)."""

    def __init__(self, period_s: float):
        self.period_s = period_s
        self._last = {}
        self._held = {}

    def take(self, topic: str, t_s: float, item=None) -> bool:
        last = self._last.get(topic)
        if self.period_s > 0 and last is not None and t_s - last < self.period_s:
            self._held[topic] = item
            return False
        self._last[topic] = t_s
        self._held.pop(topic, None)
        return True

    def held(self) -> list:
        """The last dropped message of each topic that had none taken after it; cleared."""
        items, self._held = list(self._held.values()), {}
        return items


class Recorder:
    """An MCAP file being written: add(topic, type name, CDR bytes, receive time [ns])."""

    def __init__(self, path, definitions: MsgDefinitions | None = None):
        from mcap.writer import CompressionType
        from mcap.writer import Writer
        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, 'wb')  # noqa: SIM115 (closed in close)
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library='betty recorder_node')
        self.definitions = definitions or MsgDefinitions()
        self._schemas, self._channels, self.counts = {}, {}, {}
        self._sequence = 0
        self.closed = False

    def channel(self, topic: str, type_name: str, qos_yaml: str = '') -> int:
        if topic not in self._channels:
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(
                    name=type_name, encoding=SCHEMA_ENCODING,
                    data=self.definitions.schema(type_name).encode())
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding=MESSAGE_ENCODING,
                schema_id=self._schemas[type_name],
                metadata={'offered_qos_profiles': qos_yaml} if qos_yaml else {})
            self.counts[topic] = 0
        return self._channels[topic]

    def add(self, topic: str, type_name: str, data: bytes, log_time_ns: int,
            publish_time_ns: int | None = None) -> None:
        if self.closed:
            return
        channel = self.channel(topic, type_name)
        self._sequence += 1
        self._writer.add_message(channel, log_time=log_time_ns, data=bytes(data),
                                 publish_time=publish_time_ns or log_time_ns,
                                 sequence=self._sequence)
        self.counts[topic] += 1

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._writer.finish()
            self._file.close()

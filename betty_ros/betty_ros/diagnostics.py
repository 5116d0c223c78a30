"""/diagnostics messages, built one way for every node (message types only, no node).

Values are text on the wire (diagnostic_msgs/KeyValue); `format_value` writes them once:
bools as 'true' / 'false', non-finite floats as '' (no value), other floats with 9
significant digits, everything else with str().
"""
from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}


def format_value(value) -> str:
    """A diagnostic value as the KeyValue text."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:.9g}' if math.isfinite(value) else ''
    return str(value)


def key_values(values: dict | None) -> list:
    """{key: value} -> [KeyValue], in order."""
    return [KeyValue(key=str(k), value=format_value(v)) for k, v in (values or {}).items()]


def level_byte(level) -> bytes:
    """A level given as bytes (DiagnosticStatus.OK ...) or int 0-3 -> bytes."""
    return level if isinstance(level, bytes) else bytes([int(level)])


def status(name: str, level, message: str, values: dict | None = None,
           hardware_id: str = '') -> DiagnosticStatus:
    """One DiagnosticStatus."""
    return DiagnosticStatus(level=level_byte(level), name=name, message=message,
                            hardware_id=hardware_id, values=key_values(values))


def array(stamp, statuses) -> DiagnosticArray:
    """DiagnosticArray of statuses, stamped `stamp` (builtin_interfaces/Time)."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = list(statuses)
    return msg


def node_array(node, level, name, hardware_id, message, values) -> DiagnosticArray:
    """One status in an array stamped with `node`'s clock."""
    return array(node.get_clock().now().to_msg(),
                 [status(name, level, message, values, hardware_id)])

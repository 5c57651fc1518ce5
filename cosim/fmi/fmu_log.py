"""FMU log messages, routed to the instance that logged them.

FMI 2.0: fmpy's native logger proxy keeps a single Python target, so there is one logger
callback per process; it dispatches on the instance name each message carries. FMI 3.0:
a message carries no instance name (and no printf arguments), so each instance passes a
callback of its own (``message_callback``). Each live instance keeps its last messages
for the error reports (``FMUCallError``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING

from cosim.fmi import fmpy_bridge

if TYPE_CHECKING:
    from fmpy.fmi2 import fmi2CallbackFunctions

STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
LOG_LENGTH = 20  # messages kept per instance for error reports
MESSAGE_LENGTH = 2000  # characters kept of each: an FMU may log megabytes

_logs: dict[str, list[deque[str]]] = {}  # live instance name -> their logs
_callback_struct = None


def status_name(status: int) -> str:
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status)


def callbacks() -> fmi2CallbackFunctions:
    """The process's callback struct, made on first use and kept alive for every instance."""
    global _callback_struct
    if _callback_struct is None:
        _callback_struct = fmpy_bridge.callback_functions(_dispatch)
    return _callback_struct


def new_log() -> deque[str]:
    return deque(maxlen=LOG_LENGTH)


def register(instance_name: str, log: deque[str]) -> None:
    _logs.setdefault(instance_name, []).append(log)


def unregister(instance_name: str, log: deque[str]) -> None:
    logs = _logs.get(instance_name, [])
    logs[:] = [other for other in logs if other is not log]
    if not logs:
        _logs.pop(instance_name, None)


def message_callback(log: deque[str]) -> Callable[[object, int, bytes, bytes], None]:
    """An FMI 3.0 ``logMessage(instanceEnvironment, status, category, message)`` that appends to ``log``."""

    def log_message(environment: object, status: int, category: bytes, message: bytes) -> None:
        log.append(f"[{status_name(status)}] {_text(message)}")

    return log_message


def _text(message: bytes | None) -> str:
    """The message as text, cut at ``MESSAGE_LENGTH`` characters (saying how long it was)."""
    if not message:
        return ""
    text = message[: MESSAGE_LENGTH + 1].decode("utf-8", "replace")
    return text[:MESSAGE_LENGTH] + f"... ({len(message)} bytes)" if len(text) > MESSAGE_LENGTH else text


def _dispatch(environment: object, instance_name: bytes, status: int, category: bytes, message: bytes) -> None:
    name = instance_name.decode("utf-8", "replace") if instance_name else ""
    label = status_name(status)
    text = _text(message)
    entry = f"[{label}] {text}"
    if name in _logs:
        targets = _logs[name]
    else:  # an FMU that logs under another name: every live instance may need to know
        targets = [log for logs in _logs.values() for log in logs]
        entry = f"[{label}] ({name}) {text}"
    for log in targets:
        log.append(entry)

"""The exceptions of rampguard (raised by the Rust core with the numbers that explain them)."""

from __future__ import annotations

from typing import List, Optional, Tuple


class ScenarioError(ValueError):
    """A scenario that cannot be used: unparsable TOML, a bad ``set`` path or value, or a
    validation problem. ``problems`` holds one ``(path, value, rule)`` tuple per problem, e.g.
    ``("numerics.dx", "-1", "must be finite and > 0")``."""

    def __init__(self, message: str, problems: List[Tuple[str, str, str]]):
        super().__init__(message)
        self.problems = [tuple(p) for p in problems]


class SimulationError(RuntimeError):
    """A run broke down numerically (the plant or a detector produced a value it cannot go on
    from); the message carries the time and the numbers."""


class RecordError(ValueError):
    """A monitor record refused: ``kind`` (``json``, ``field``, ``backwards``, ``early``,
    ``header``, ``detector``), the ``field`` at fault (or None) and the input ``line``."""

    def __init__(self, message: str, kind: str, field: Optional[str], line: int):
        super().__init__(message)
        self.kind = kind
        self.field = field
        self.line = line

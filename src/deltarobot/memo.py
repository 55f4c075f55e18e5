"""Per-process reuse of what runs build from their settings: the validated scenarios of
a sweep's samples, the robots, the references, the prepared runs (robots, reference,
feasibility check), the controllers' designs and the samples of a reference the
feasibility check takes.

A sweep's worker runs many cases that share most of their settings: the five
controllers of one Monte-Carlo sample share the scenario, the robots and the
reference; the samples of a sweep that varies the payload share the reference (its
geometry does not change); cases that vary only the plant share the controllers'
designs (an MPC's takes longer than its run). Each :class:`Memo` keeps the last few
values, keyed by exactly the settings they are built from (:func:`settings_key`), so
a case builds only what its settings change. A reused controller is
:meth:`~deltarobot.control.base.Controller.reset` by the closed loop before it runs,
which gives the same run as a freshly built one (tested for every built-in
controller); controllers of one's own are not reused. :func:`disabled` turns every
memo off (the reference the memo's runs are tested against).

The design memo is generic: any builder keyed by what its design depends on (the
model robot, the sampling period, the options) can use :data:`DESIGNS`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
from collections import OrderedDict
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from .util import jsonable

__all__ = ["DESIGNS", "MEMOS", "PREPARED", "ROBOTS", "SAMPLES", "SCENARIOS", "TRAJECTORIES",
           "Memo", "disabled", "file_stamp", "robot_key", "settings_key"]

T = TypeVar("T")


class Memo:
    """The `size` most recently used values, by key.

    Attributes
    ----------
    hits, misses : int
        Lookups answered from the memo, and builds.
    """

    def __init__(self, size: int) -> None:
        self.size = int(size)
        self.enabled = True
        self.hits = 0
        self.misses = 0
        self._values: OrderedDict[str, Any] = OrderedDict()

    def get(self, key: str, build: Callable[[], T]) -> T:
        """The value stored under `key`, or ``build()`` (stored, unless disabled)."""
        if not self.enabled:
            return build()
        if key in self._values:
            self._values.move_to_end(key)
            self.hits += 1
            return self._values[key]
        value = build()
        self.misses += 1
        self._values[key] = value
        while len(self._values) > self.size:
            self._values.popitem(last=False)
        return value

    def clear(self) -> None:
        """Forget every value (the counts too)."""
        self._values.clear()
        self.hits = self.misses = 0

    def __len__(self) -> int:
        return len(self._values)


#: Validated scenarios of a sweep's samples, by the sweep and the sample's values
SCENARIOS = Memo(8)
#: Robots (the plant's and the model's) by the settings they are built from
ROBOTS = Memo(16)
#: References (trajectories) by their settings and the geometry they are placed on
TRAJECTORIES = Memo(8)
#: Prepared runs (:class:`~deltarobot.scenario.PreparedRun`) by their settings
PREPARED = Memo(8)
#: Built-in controllers by their design settings
DESIGNS = Memo(16)
#: Samples of a reference that do not depend on the robot (the feasibility check's
#: joint states, which every payload of a sweep shares), by the reference and the rate
SAMPLES = Memo(8)
#: Every memo of this module (what :func:`disabled` turns off)
MEMOS = (SCENARIOS, ROBOTS, TRAJECTORIES, PREPARED, DESIGNS, SAMPLES)


def settings_key(*parts: Any) -> str:
    """A key naming plain settings data exactly (JSON, keys sorted, NaN kept)."""
    try:  # plain data (the common case): no conversion pass
        return json.dumps(list(parts), sort_keys=True)
    except TypeError:  # numpy values and the like
        return json.dumps(jsonable(list(parts), nan_to_none=False), sort_keys=True)


def file_stamp(path: str | Path) -> list[Any]:
    """(path, size, modification time) of a file the settings name, so that a file
    changed on disk is read again; None fields when it does not exist."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        return [str(p), None, None]
    return [str(p.resolve()), st.st_size, st.st_mtime_ns]


def robot_key(robot: Any) -> list[Any]:
    """Names a robot exactly: the ``repr`` of each compared field of the (frozen)
    dataclass, which spells every parameter (floats in their shortest exact form);
    where it was read from (``source``) is left out."""
    return [type(robot).__name__] + [repr(getattr(robot, f.name))
                                     for f in dataclasses.fields(robot) if f.compare]


@contextlib.contextmanager
def disabled() -> Iterator[None]:
    """Build everything afresh inside the block (a reference for the memo's runs)."""
    saved = [m.enabled for m in MEMOS]
    for m in MEMOS:
        m.enabled = False
    try:
        yield
    finally:
        for m, on in zip(MEMOS, saved, strict=True):
            m.enabled = on

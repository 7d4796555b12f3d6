"""Run functions for the sweep tests: the synthetic run plus logging and fault injection.

Test-control parameters (removed before the synthetic run sees the rest):

- ``test.log``: path of a file that gets one line ``<pid> <parameters>`` per invocation (an
  ``O_APPEND`` write, atomic for short lines), to count how often each run executed;
- ``test.crash_marker`` with ``test.crash_if = [NAME, VALUE]``: the first invocation whose
  parameter NAME equals VALUE creates the marker and kills its own process with ``os._exit``
  (a worker dying mid-run); later invocations run normally;
- ``test.always_crash = true``: every invocation kills its process;
- ``test.hang = true``: the invocation never returns (a call hung inside an FMU).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cosim.sweep.synthetic import synthetic_run


def logged_run(scenario: str, parameters: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`synthetic_run` with the test-control parameters above."""
    params = dict(parameters)
    log = params.pop("test.log", None)
    marker = params.pop("test.crash_marker", None)
    crash_if = params.pop("test.crash_if", None)
    always = params.pop("test.always_crash", False)
    hang = params.pop("test.hang", False)
    if log is not None:
        line = f"{os.getpid()} {json.dumps(dict(parameters), sort_keys=True)}\n"
        fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
        try:
            os.write(fd, line.encode())
        finally:
            os.close(fd)
    if always:
        os._exit(13)
    while hang:  # only a run_timeout (its worker ended) gets out of this
        time.sleep(1.0)
    crash = crash_if is not None and parameters.get(crash_if[0]) == crash_if[1]
    if crash and marker is not None and not Path(marker).exists():
        Path(marker).write_text("crashed once\n")
        os._exit(13)
    return synthetic_run(scenario, params)


def invocations(log: Path, with_pid: bool = False) -> list[Any]:
    """Parameters of every logged invocation in order (``(pid, parameters)`` with ``with_pid``)."""
    if not log.exists():
        return []
    out = []
    for line in log.read_text().splitlines():
        pid, _, text = line.partition(" ")
        out.append((int(pid), json.loads(text)) if with_pid else json.loads(text))
    return out


def comparable(rows: list[dict[str, Any]], drop: frozenset[str] = frozenset()) -> list[dict]:
    """Rows made comparable: NaN -> "nan" (NaN != NaN), null cells and ``drop`` columns removed.

    A table cell is null where a row has no such metric (an error row has no metrics), so a
    missing key and a ``None`` value mean the same.
    """
    return [
        {
            k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
            for k, v in row.items()
            if k not in drop and v is not None
        }
        for row in rows
    ]

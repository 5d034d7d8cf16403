"""Scenarios and outcomes: scenario files (RON) as dicts, with ``wholearm check``'s
errors, and the names of episode outcomes.
"""

from __future__ import annotations

import json
import os
from typing import Any, Union

from . import _core


#: Outcome names by code: ``infos["outcome"][i]`` is an index into this tuple, or -1
#: while env i's episode goes on.
OUTCOMES: tuple[str, ...] = tuple(_core.OUTCOMES)

#: A scenario: a path to a ``.ron`` file or a dict as :func:`load_scenario` returns.
ScenarioLike = Union[str, "os.PathLike[str]", dict]


def load_scenario(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads and validates a scenario file; returns it as a dict (every section, with
    the defaults filled in). Enum values appear as serde spells them (``"Region"``,
    ``{"Box": {"half_extents": [...]}}``). The dict can be changed and passed wherever a
    scenario is taken; it is validated again there.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a malformed or
    invalid one, with the message ``wholearm check`` prints (file, line:column or field,
    reason).
    """
    return json.loads(_core.scenario_json(path))


def check(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Checks a scenario file as ``wholearm check`` does; returns what it describes
    (``name``, ``links_per_arm``, ``actions``, ``state_dim``, ``test_points``,
    ``reach``) or raises ``ValueError`` with the CLI's message."""
    return _core.check(path)

"""The real CLI in a subprocess (``python -m mapcli``), as a station script runs it.

:func:`run_mapcli` is the one way tests run a command to completion;
:func:`mapcli_argv` and :func:`station_env` serve tests that need a process in
the background or on a terminal. The environment drops ``MAPCLI_MODEL_DIR`` and
``MAPCLI_DEBUG`` so the caller's shell cannot change what a test sees.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

SPAN_REASON_KEYS = frozenset({"kind", "axis", "direction", "t_start_s", "t_end_s", "peak_sd",
                              "peak", "unit", "text"})
REASON_KEYS = {"span": SPAN_REASON_KEYS,
               "transient": SPAN_REASON_KEYS | {"change", "value", "good_min", "good_max"}}
"""The keys of an assessment's ``reasons`` JSON objects, per ``kind`` (docs/station.md)."""

TIMEOUT_S = 300  # a safety net against a hung child on the loaded 2-core box, not a timing


def mapcli_argv(*args: Any) -> list[str]:
    """The argv of ``python -m mapcli ARGS`` in this interpreter (the test venv)."""
    return [sys.executable, "-m", "mapcli", *map(str, args)]


def station_env() -> dict[str, str]:
    """This process's environment without the variables that change mapcli's defaults."""
    return {k: v for k, v in os.environ.items() if k not in ("MAPCLI_MODEL_DIR", "MAPCLI_DEBUG")}


def run_mapcli(*args: Any, cwd: Path | None = None, env: Mapping[str, str] | None = None,
               timeout: float = TIMEOUT_S) -> subprocess.CompletedProcess[str]:
    """Run ``python -m mapcli ARGS`` to completion; stdout and stderr captured as text.

    ``env`` replaces the environment (default: :func:`station_env`).
    """
    return subprocess.run(mapcli_argv(*args), cwd=cwd,
                          env=dict(env) if env is not None else station_env(),
                          capture_output=True, text=True, timeout=timeout)


def tree(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (relative path -> bytes): a directory's full state."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def assert_trouble(result: subprocess.CompletedProcess[str], *fragments: str,
                   json_lines: bool = False) -> str:
    """Exit 2, one ``Error:`` line holding every fragment, no traceback; returns the message."""
    assert result.returncode == 2, (result.returncode, result.stderr, result.stdout)
    assert "Traceback" not in result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("Error: "), lines[0]
    message = lines[0].removeprefix("Error: ")
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    if json_lines:
        records = [json.loads(line) for line in result.stdout.splitlines()]
        assert len(records) == 1, result.stdout
        assert records[0]["error"] == message
    return message

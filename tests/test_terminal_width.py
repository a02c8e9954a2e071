"""The assess table fits the terminal it prints to (issue 28 item 1): at 80 columns it
used to fold every path into one-letter rows and push the verdict off the screen.

The real CLI runs on a pseudo-terminal of each width (stdin and stdout on it, as at a
station's screen; stderr to a pipe, so no progress bar), on the sample model and two
sample logs: rep_01 passes, rep_02 fails. The helpers that shorten names and word the
why cell are checked with exact strings, and the layout on made-up rows through a rich
console of a given width (no CLI: fast)."""

from __future__ import annotations

import fcntl
import io
import os
import pty
import re
import struct
import subprocess
import termios
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from helpers.cli import mapcli_argv, run_mapcli, station_env
from rich.cells import cell_len

from mapcli.assess_table import (
    common_folder,
    fitted_table,
    middle_ellipsis,
    reason_sentence,
    why_text,
)

REPO = Path(__file__).resolve().parent.parent
FOLDER = "sample_logs/screwing/dataset1/"
LOGS = (f"{FOLDER}rep_01.mcap", f"{FOLDER}rep_02.mcap")
AXIS_HEADERS = ["fx", "fy", "fz", "tx", "ty", "tz"]
# rep_02's why: the conformity check's sentence (its numbers, in the operator's units)
REP_02_WHY = ("unlike the good runs: Tz drops 2.3x sharper than any good run's (0.04 N·m per "
              "sample; good runs 0.0139-0.0174 N·m per sample)")
_ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def on_terminal(columns: int, *options: str, rows: int = 50) -> tuple[int, list[str]]:
    """Exit code and the lines ``mapcli assess`` prints on a ``columns``-wide terminal."""
    if not (REPO / LOGS[0]).exists():
        pytest.skip("sample_logs/ not generated (mapcli simulate sample_logs --seed 0)")
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, columns, 0, 0))
    env = {k: v for k, v in station_env().items() if k not in ("COLUMNS", "LINES")}
    env.update(TERM="xterm-256color", LC_ALL="C.UTF-8")
    proc = subprocess.Popen(
        mapcli_argv("assess", "-m", "sample_logs/model", *options, *LOGS), cwd=REPO,
        env=env, stdin=slave, stdout=slave, stderr=subprocess.PIPE)
    os.close(slave)
    seen = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not chunk:
            break
        seen += chunk
    os.close(master)
    assert proc.stderr is not None
    stderr = proc.stderr.read().decode()
    code = proc.wait(timeout=120)
    assert "Traceback" not in stderr, stderr
    text = _ANSI.sub("", seen.decode("utf-8")).replace("\r", "")
    return code, text.splitlines()


@pytest.fixture(scope="module")
def screens() -> dict[tuple[int, str], tuple[int, list[str]]]:
    """One CLI call per (width, option), made when first asked for."""
    return {}


def screen(screens: dict[tuple[int, str], Any], columns: int,
           option: str = "") -> tuple[int, list[str]]:
    if (columns, option) not in screens:
        screens[columns, option] = on_terminal(columns, *([option] if option else []))
    return screens[columns, option]


def header_cells(lines: list[str]) -> list[str]:
    header = next(line for line in lines if line.startswith("verdict"))
    return [cell.strip() for cell in header.split("┃")]


def row_of(lines: list[str], name: str) -> str:
    found = [line for line in lines if name in line]
    assert len(found) == 1, (name, lines)  # the name on one line, never wrapped
    return found[0]


@pytest.mark.parametrize("columns", [60, 80, 100, 200, 280])
def test_the_table_fits_and_shows_every_verdict(screens, columns: int) -> None:
    code, lines = screen(screens, columns)
    assert code == 1  # rep_02 fails: the exit code is as before
    assert lines, "no output"
    too_wide = [line for line in lines if cell_len(line) > columns]
    assert not too_wide, too_wide
    assert lines[0].rstrip() == f"logs in {FOLDER}"  # the common folder, said once
    assert header_cells(lines)[0] == "verdict"
    assert row_of(lines, "rep_01.mcap").startswith("PASS ")
    assert row_of(lines, "rep_02.mcap").startswith("FAIL ")
    assert not any("sample_logs/" in line for line in lines[1:])
    assert len(lines) == 5  # title, header, rule, two rows


def test_narrow_terminals_drop_the_feature_columns_and_cut_the_why_sentence(screens):
    _, lines = screen(screens, 60)
    assert header_cells(lines) == ["verdict", "log", "p(success)", "why"]
    why = row_of(lines, "rep_02.mcap").split("│")[-1].strip()
    assert why.endswith("…") and REP_02_WHY.startswith(why[:-1])


def test_at_80_columns_the_verdict_the_name_and_the_sentence_stay(screens):
    _, lines = screen(screens, 80)
    assert header_cells(lines) == ["verdict", "log", "p(success)", "why"]
    cells = [c.strip() for c in row_of(lines, "rep_02.mcap").split("│")]
    assert cells[:3] == ["FAIL", "rep_02.mcap", "0.000"]
    assert cells[3].endswith("…") and REP_02_WHY.startswith(cells[3][:-1])
    assert cells[3].startswith("unlike the good runs: Tz drops")


def test_wide_terminals_show_the_feature_columns(screens):
    _, lines = screen(screens, 280)
    assert header_cells(lines) == ["verdict", "log", "p(success)", *AXIS_HEADERS, "why",
                                   "time s"]
    cells = [c.strip() for c in row_of(lines, "rep_02.mcap").split("│")]
    assert all(re.fullmatch(r"-?\d\.\d{3}", c) for c in cells[3:9]), cells
    assert cells[9] == f"{REP_02_WHY} (and 3 more reasons)"


def test_wide_keeps_the_feature_columns_on_a_narrower_terminal(screens):
    code, lines = screen(screens, 100, "--wide")
    assert code == 1
    assert all(cell_len(line) <= 100 for line in lines), lines
    assert header_cells(lines)[:9] == ["verdict", "log", "p(success)", *AXIS_HEADERS]
    assert row_of(lines, "rep_01.mcap").startswith("PASS ")
    assert row_of(lines, "rep_02.mcap").startswith("FAIL ")


def test_off_a_terminal_the_table_is_complete(tmp_path):
    """A pipe (a station's log file) gets the whole table: nothing cut."""
    if not (REPO / LOGS[0]).exists():
        pytest.skip("sample_logs/ not generated (mapcli simulate sample_logs --seed 0)")
    result = run_mapcli("assess", "-m", "sample_logs/model", *LOGS, cwd=REPO)
    assert result.returncode == 1, result.stderr
    lines = result.stdout.splitlines()
    assert "…" not in result.stdout
    assert header_cells(lines)[3:9] == AXIS_HEADERS
    assert f"{REP_02_WHY} (and 3 more reasons)" in row_of(lines, "rep_02.mcap")


# --- the helpers ----------------------------------------------------------------------


def test_common_folder_takes_whole_components_and_leaves_each_name():
    assert common_folder(list(LOGS)) == (FOLDER, ["rep_01.mcap", "rep_02.mcap"])
    assert common_folder(["runs/dataset1/rep_01.mcap", "runs/dataset10/rep_01.mcap"]) == (
        "runs/", ["dataset1/rep_01.mcap", "dataset10/rep_01.mcap"])
    assert common_folder(["/data/line3/part_7.mcap"]) == ("/data/line3/", ["part_7.mcap"])
    assert common_folder(["/a.mcap", "/b.mcap"]) == ("/", ["a.mcap", "b.mcap"])
    assert common_folder(["runs/a.mcap", "runs/a.mcap"]) == ("runs/", ["a.mcap", "a.mcap"])
    assert common_folder(["rosbag/run_1", "rosbag/run_1/extra"]) == (
        "rosbag/", ["run_1", "run_1/extra"])
    assert common_folder(["rep_01.mcap", "runs/rep_02.mcap"]) == (
        "", ["rep_01.mcap", "runs/rep_02.mcap"])
    assert common_folder(["/runs/a.mcap", "runs/b.mcap"]) == ("", ["/runs/a.mcap",
                                                                  "runs/b.mcap"])
    assert common_folder(["./runs/a.mcap", "runs/b.mcap"]) == ("runs/", ["a.mcap", "b.mcap"])
    assert common_folder([]) == ("", [])


def test_middle_ellipsis_keeps_the_end_of_a_name():
    assert middle_ellipsis("rep_01.mcap", 11) == "rep_01.mcap"
    assert middle_ellipsis("rep_01.mcap", 40) == "rep_01.mcap"
    assert middle_ellipsis("part_000123_station3.mcap", 16) == "part_…tion3.mcap"
    assert middle_ellipsis("screwing/dataset1/rep_02.mcap", 11) == "scr…02.mcap"
    assert middle_ellipsis("rep_01.mcap", 10) == "rep…1.mcap"
    assert middle_ellipsis("rep_01.mcap", 4) == "r…ap"
    assert middle_ellipsis("rep_01.mcap", 2) == "…p"
    assert middle_ellipsis("rep_01.mcap", 1) == "…"
    assert middle_ellipsis("rep_01.mcap", 0) == ""
    for width in range(12):
        assert len(middle_ellipsis("rep_01.mcap", width)) == width


def _transient(axis: str, change: str, direction: str) -> SimpleNamespace:
    return SimpleNamespace(kind="transient", axis=axis, change=change, direction=direction)


def _span(axis: str, direction: str, t_start: float, t_end: float) -> SimpleNamespace:
    return SimpleNamespace(kind="span", axis=axis, direction=direction, t_start=t_start,
                           t_end=t_end)


def test_each_reason_reads_as_a_sentence():
    assert reason_sentence(_transient("tz", "rise", "below")) == \
        "Tz rose more gently than any good run"
    assert reason_sentence(_transient("fz", "rise", "above")) == \
        "Fz rose more sharply than any good run"
    assert reason_sentence(_transient("fz", "drop", "below")) == \
        "Fz dropped more gently than any good run"
    assert reason_sentence(_transient("tx", "drop", "above")) == \
        "Tx dropped more sharply than any good run"
    assert reason_sentence(_span("tz", "below", 4.344, 5.369)) == \
        "Tz was below the success band from 4.3 to 5.4 s"
    assert reason_sentence(_span("fx", "above", 0.0, 1.25)) == \
        "Fx was above the success band from 0.0 to 1.2 s"


def _result(verdict: str, *reasons: Any, log: str = "runs/rep.mcap", **more: Any) -> Any:
    return SimpleNamespace(log=log, verdict=verdict, p_success=1.0 if verdict == "pass" else 0.0,
                           features=(0.1, -0.2, 0.3, -0.4, 0.5, -0.6),
                           axes=tuple(AXIS_HEADERS), elapsed_s=0.05, reasons=reasons,
                           guard=more.get("guard"), review=more.get("review"))


def test_the_why_cell_says_the_first_reason_and_how_many_more():
    rise = _transient("tz", "rise", "below")
    span = _span("tx", "above", 5.0, 5.3)
    assert why_text(_result("fail", rise)) == "Tz rose more gently than any good run"
    assert why_text(_result("fail", rise, span)) == \
        "Tz rose more gently than any good run (and 1 more reason)"
    assert why_text(_result("fail", span, rise, rise)) == \
        "Tx was above the success band from 5.0 to 5.3 s (and 2 more reasons)"
    assert why_text(_result("pass", rise)) == ""  # a PASS shows none (docs/station.md)
    assert why_text(_result("fail", rise, guard="rate")) == \
        "logged at another wrench rate than the training runs"


def _render(width: int, results: list[Any], wide: bool = False) -> list[str]:
    from rich.console import Console

    console = Console(file=io.StringIO(), width=width, color_system=None, highlight=False,
                      force_terminal=True)  # a terminal of this width
    console.print(fitted_table(console, results, wide=wide))
    return console.file.getvalue().splitlines()  # type: ignore[attr-defined]


def test_long_names_are_cut_in_the_middle_and_errors_keep_their_row():
    long = "line3/2026-05-01/part_000123_after_the_tool_change.mcap"
    results = [_result("pass", log=f"/data/{long}"),
               _result("fail", _span("fz", "below", 1.0, 2.0), log="/data/line4/rep_2.mcap"),
               SimpleNamespace(log="/data/line4/missing.mcap", error="no such file")]
    lines = _render(60, results)
    assert all(cell_len(line) <= 60 for line in lines), lines
    assert lines[0].rstrip() == "logs in /data/"
    rows = [[c.strip() for c in line.split("│")] for line in lines[3:]]
    assert [r[0] for r in rows] == ["PASS", "FAIL", "ERROR"]
    assert rows[0][1] == "line3…hange.mcap" == middle_ellipsis(long, 16)  # rich's width
    assert rows[1][1] == "line4/rep_2.mcap"
    assert rows[2][3].startswith("not assessed")
    wide = _render(200, results)
    assert f"│ {long} │" in wide[3]  # room enough: the whole name


def test_the_feature_columns_show_only_when_nothing_else_is_cut():
    """110 columns hold the numbers beside an empty why column, not beside a sentence."""
    passes = [_result("pass", log="runs/rep_01.mcap"), _result("pass", log="runs/rep_02.mcap")]
    lines = _render(110, passes)
    assert header_cells(lines)[3:9] == AXIS_HEADERS
    failed = [passes[0], _result("fail", _transient("tz", "rise", "below"),
                                 _span("tx", "above", 5.0, 5.3), log="runs/rep_02.mcap")]
    lines = _render(110, failed)
    assert header_cells(lines) == ["verdict", "log", "p(success)", "why", "time s"]
    assert "Tz rose more gently than any good run (and 1 more reason)" in lines[-1]
    assert all(cell_len(line) <= 110 for line in lines)
    assert header_cells(_render(110, failed, wide=True))[3:9] == AXIS_HEADERS

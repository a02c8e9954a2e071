"""Report pictures: written where asked, valid PNGs of a station screen's size, reproducible,
and one clean line when matplotlib is missing."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from helpers.cli import mapcli_argv, run_mapcli
from helpers.png import assert_station_picture, colour_count, png_pixels
from typer.testing import CliRunner

pytest.importorskip("matplotlib")

from mapcli.cli import app  # noqa: E402

MISSING = "Error: --report needs matplotlib, which is not installed; pip install 'mapcli[plot]'"


@pytest.fixture(scope="module")
def assessed(toy_model, toy_dataset, tmp_path_factory):
    """One assess --report --json run over a pass, a fail and an unreadable log."""
    out = tmp_path_factory.mktemp("report")
    junk = out / "junk.mcap"
    junk.write_bytes(b"\x00" * 64)
    result = run_mapcli("assess", "-m", toy_model, "--json", "--report", out / "pictures",
                        toy_dataset / "rep_01.mcap", toy_dataset / "rep_08.mcap", junk)
    return result, out / "pictures"


def test_assess_report_writes_one_picture_per_log(assessed):
    result, pictures = assessed
    assert result.returncode == 2, result.stderr  # the junk log is trouble
    assert sorted(p.name for p in pictures.iterdir()) == ["junk.png", "rep_01.png",
                                                          "rep_08.png"]
    for picture in pictures.iterdir():
        assert_station_picture(picture)
    records = [json.loads(line) for line in result.stdout.splitlines()]
    assert [r.get("verdict", "error") for r in records] == ["pass", "fail", "error"]
    assert [Path(r["report"]).name for r in records] == ["rep_01.png", "rep_08.png",
                                                         "junk.png"]
    assert "Traceback" not in result.stderr


def test_a_pass_and_a_fail_differ_at_a_glance(assessed):
    from mapcli.pictures import FAIL_COLOUR, FRAME_PX, PASS_COLOUR

    _, pictures = assessed
    passed, failed = png_pixels(pictures / "rep_01.png"), png_pixels(pictures / "rep_08.png")
    frame = (slice(0, FRAME_PX // 2), slice(None))  # the top edge of the verdict frame
    banner = (slice(30, 150), slice(30, 340))      # the verdict box
    for region in (frame, banner):
        assert colour_count(passed[region], PASS_COLOUR) > 0.5 * passed[region][..., 0].size
        assert colour_count(failed[region], FAIL_COLOUR) > 0.5 * failed[region][..., 0].size
        assert colour_count(passed[region], FAIL_COLOUR) == 0
        assert colour_count(failed[region], PASS_COLOUR) == 0


def test_the_first_reason_is_highlighted_only_when_there_is_one(toy_model, toy_dataset,
                                                                 tmp_path):
    from dataclasses import replace

    from mapcli.pictures import HIGHLIGHT_COLOUR, assessment_view, draw_assessment
    from mapcli.station import load_assessor

    assessor = load_assessor(toy_model)
    failed = assessor.assess(toy_dataset / "rep_08.mcap", jobs=1)
    assert failed.reasons, "the toy failure leaves its band"
    quiet = replace(failed, reasons=())  # the same run, as if it had stayed in its band
    counts = []
    for name, assessment in (("with.png", failed), ("without.png", quiet)):
        view = assessment_view(assessor, assessment, threshold=0.5)
        counts.append(colour_count(png_pixels(draw_assessment(view, tmp_path / name)),
                                   HIGHLIGHT_COLOUR))
    assert counts[0] > 500 and counts[1] == 0, counts


def test_the_picture_speaks_plain_words_with_ticks_on_every_strip(toy_model, toy_dataset):
    from matplotlib.text import Text

    from mapcli.pictures import assessment_figure, assessment_view
    from mapcli.station import load_assessor

    assessor = load_assessor(toy_model)
    view = assessment_view(assessor, assessor.assess(toy_dataset / "rep_08.mcap", jobs=1),
                           threshold=0.5)
    figure = assessment_figure(view)
    figure.canvas.draw()  # tick labels are made at draw time
    words = " ".join(t.get_text() for t in figure.findobj(Text))
    for formula in ("eq.", "BC_k", "ln N", "σ", "−ln"):
        assert formula not in words
    assert "difference from demo" in words
    plots = [ax for ax in figure.axes if ax.axison]
    assert len(plots) == 2 * len(assessor.demo.axes)  # a wrench plot and a strip per axis
    for ax in plots:
        assert [t.get_text() for t in ax.get_yticklabels() if t.get_text()], ax.get_title()
        assert [t.get_text() for t in ax.get_xticklabels() if t.get_text()], ax.get_title()


def test_assess_report_is_byte_reproducible(assessed, toy_model, toy_dataset, tmp_path):
    _, pictures = assessed  # drawn in this session: same bytes is a same-machine promise
    again = run_mapcli("assess", "-m", toy_model, "-q", "--report", tmp_path,
                       toy_dataset / "rep_08.mcap", process=True)  # and in another process
    assert again.returncode == 1, again.stderr
    assert (tmp_path / "rep_08.png").read_bytes() == (pictures / "rep_08.png").read_bytes()


def test_same_stem_twice_is_refused_before_any_work(toy_model, toy_dataset, tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(toy_dataset / "rep_01.mcap", other / "rep_01.mcap")
    result = run_mapcli("assess", "-m", toy_model, "--report", tmp_path / "pictures",
                        toy_dataset / "rep_01.mcap", other / "rep_01.mcap")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"Error: {toy_dataset / 'rep_01.mcap'} and {other / 'rep_01.mcap'} would both be "
        "reported as rep_01.png; assess them in separate calls with separate --report folders"]
    assert not (tmp_path / "pictures").exists()


def test_train_report(toy_model, toy_dataset, tmp_path):
    model = tmp_path / "model"
    shutil.copytree(toy_model, model)
    result = run_mapcli("train", toy_dataset / "labels.csv", "-m", model, "-j", "1",
                        "--report", tmp_path / "pictures")
    assert result.returncode == 0, result.stderr
    assert_station_picture(tmp_path / "pictures" / "train.png")
    assert f"report: {tmp_path / 'pictures' / 'train.png'}" in result.stderr


@pytest.mark.parametrize("command", ["assess", "train"])
def test_missing_matplotlib_is_one_clean_line(command, toy_model, toy_dataset, tmp_path,
                                              monkeypatch):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    model = tmp_path / "model"
    shutil.copytree(toy_model, model)
    before = (model / "manifest.json").read_bytes()
    args = ([command, "-m", str(model), "--report", str(tmp_path / "pictures")]
            + ([str(toy_dataset / "rep_01.mcap")] if command == "assess"
               else [str(toy_dataset / "labels.csv")]))
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    assert result.stderr.strip().splitlines() == [MISSING]
    assert result.stdout == ""
    assert not (tmp_path / "pictures").exists()
    assert (model / "manifest.json").read_bytes() == before  # train did nothing


def test_matplotlib_is_imported_only_for_reports(toy_model, toy_dataset):
    code = ("import sys\nfrom mapcli.cli import main\nsys.argv = ['mapcli', 'assess', '-m', "
            f"{str(toy_model)!r}, {str(toy_dataset / 'rep_01.mcap')!r}]\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            "print('matplotlib' in sys.modules, file=sys.stderr)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.stderr.strip().splitlines()[-1] == "False", result.stderr


# --- progress bars (on a terminal only) ---------------------------------------


def _run_with_terminal_stderr(args, stdout_path: Path) -> tuple[int, str]:
    """Run mapcli with stderr on a pseudo-terminal and stdout to a file."""
    import os
    import pty
    import select

    master, slave = pty.openpty()
    with open(stdout_path, "wb") as out:
        proc = subprocess.Popen(mapcli_argv(*args),
                                stdout=out, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    seen = b""
    while True:
        ready, _, _ = select.select([master], [], [], 0.1)
        if ready:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the child closed the terminal
                break
            if not chunk:
                break
            seen += chunk
        elif proc.poll() is not None:
            break
    os.close(master)
    return proc.wait(timeout=120), seen.decode("utf-8", "replace")


def test_progress_bar_on_a_terminal_leaves_stdout_alone(toy_model, toy_dataset, tmp_path):
    logs = [toy_dataset / "rep_01.mcap", toy_dataset / "rep_08.mcap"]
    code, terminal = _run_with_terminal_stderr(["assess", "-m", toy_model, "--json", *logs],
                                               tmp_path / "out.jsonl")
    assert code == 1
    assert "assess" in terminal and "2/2" in terminal  # the bar, on stderr
    records = [json.loads(line) for line in (tmp_path / "out.jsonl").read_text().splitlines()]
    assert [r["verdict"] for r in records] == ["pass", "fail"]  # stdout kept its lines
    assert '"verdict"' not in terminal


def test_no_progress_bar_off_a_terminal_or_when_quiet(toy_dataset, tmp_path):
    logs = [toy_dataset / "rep_01.mcap", toy_dataset / "rep_02.mcap"]
    plain = run_mapcli("ingest", "--out-dir", tmp_path, *logs)
    assert plain.returncode == 0 and "\x1b[" not in plain.stderr
    assert plain.stderr.count(" -> ") == 2
    code, terminal = _run_with_terminal_stderr(["ingest", "-q", "--out-dir", tmp_path, *logs],
                                               tmp_path / "out.txt")
    assert code == 0 and terminal == ""
    code, terminal = _run_with_terminal_stderr(["ingest", "--out-dir", tmp_path, *logs],
                                               tmp_path / "out.txt")
    assert code == 0 and "ingest" in terminal and "2/2" in terminal

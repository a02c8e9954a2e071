import pytest

from mapcli.errors import LabelsError
from mapcli.labels import read_labels


def write(tmp_path, text, logs=("a.mcap", "b.mcap")):
    for name in logs:
        (tmp_path / name).write_bytes(b"")
    path = tmp_path / "labels.csv"
    path.write_text(text)
    return path


def test_reads_labels_in_every_accepted_spelling(tmp_path):
    names = [f"r{i}.mcap" for i in range(10)]
    spellings = ["success", "FAILURE", "Pass", "fail", "ok", "NOK", "1", "0", "true", "False"]
    text = "log,label\n" + "".join(f"{n},{s}\n" for n, s in zip(names, spellings, strict=True))
    rows = read_labels(write(tmp_path, text, names))
    assert [r.label for r in rows] == ["success", "failure"] * 5
    assert rows[0].path == (tmp_path / "r0.mcap").resolve()


def test_optional_demo_column(tmp_path):
    rows = read_labels(write(tmp_path, "log,label,demo\na.mcap,success,d2\nb.mcap,failure,\n"))
    assert [r.demo for r in rows] == ["d2", None]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "needs columns log,label"),
        ("file,outcome\na.mcap,success\n", "needs columns log,label (found: file, outcome)"),
        ("log,label\na.mcap,maybe\n", "row 2: unknown label 'maybe' for 'a.mcap'"),
        ("log,label\nmissing.mcap,success\n", "row 2: log 'missing.mcap' does not exist"),
        ("log,label\na.mcap,success\na.mcap,failure\n", "row 3: log 'a.mcap' is listed twice"),
        ("log,label\n", "has no rows"),
    ],
)
def test_bad_labels(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(LabelsError) as info:
        read_labels(path)
    assert message in str(info.value)
    assert str(path) in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(LabelsError, match="no such labels file"):
        read_labels(tmp_path / "nope.csv")

"""The package reads as its pipeline: log -> run -> model -> features -> verdict -> station
-> CLI (docs/architecture.md). Every ``import`` of a mapcli module, at the top of a file
or inside a function, goes to the same layer or one before it, and no modules import
each other round in a circle. Read from the source with ``ast``, so a lazy import counts."""

from __future__ import annotations

import ast
from pathlib import Path

import mapcli

PACKAGE = Path(mapcli.__file__).parent

LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("base", ("errors", "numbers", "geometry", "labels", "safe_joblib", "metrics")),
    ("log", ("logs",)),
    ("run", ("runs", "run_files", "alignment", "ingest")),
    ("model", ("model",)),
    ("features", ("features", "band", "conformity", "classifier", "validation", "baselines",
                  "model_store", "demos")),
    ("verdict", ("decision", "reasons", "outcome", "verdict")),
    ("station", ("station", "pool", "cluster", "corpus", "evaluation")),
    ("cli", ("cli", "cli_assess", "cli_output", "cli_parsing", "tables", "assess_table",
             "pictures", "picture_parts", "assess_picture", "picture_words", "train_picture",
             "annotate",
             "__main__", "sim")),
)
"""Each layer's modules or packages (first part of the path below mapcli/)."""


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        name = ".".join(("mapcli", *parts[:-1])) if parts[-1] == "__init__" else \
            ".".join(("mapcli", *parts))
        out[name] = path
    return out


def _graph() -> dict[str, set[str]]:
    modules = _modules()

    def resolve(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("mapcli"):
                base = str(node.module)
                targets = [resolve(f"{base}.{a.name}") for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [resolve(a.name) for a in node.names if a.name.startswith("mapcli")]
            else:
                continue
            graph[name] |= {t for t in targets if t and t not in (name, "mapcli")}
    return graph


def _layer(module: str) -> int:
    first = module.split(".")[1]
    return next(k for k, (_, names) in enumerate(LAYERS) if first in names)


def test_every_module_has_a_layer():
    unplaced = [m for m in _modules() if m != "mapcli"
                and not any(m.split(".")[1] in names for _, names in LAYERS)]
    assert not unplaced, f"add these to a layer of tests/test_layers.py: {unplaced}"


def test_no_import_runs_back_up_the_layers():
    up = [f"{m} ({LAYERS[_layer(m)][0]}) imports {t} ({LAYERS[_layer(t)][0]})"
          for m, targets in _graph().items() if m != "mapcli"  # the package's lazy API
          for t in targets if _layer(t) > _layer(m)]
    assert not up, up


def test_no_modules_import_each_other_round_in_a_circle():
    graph = _graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    circles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    assert not circles, circles


def test_the_check_sees_a_circle_and_an_arrow_up(tmp_path, monkeypatch):
    """The walk itself: a lazy import inside a function counts."""
    package = tmp_path / "mapcli"
    (package / "logs").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "logs" / "__init__.py").write_text("")
    (package / "runs.py").write_text("from mapcli.logs import thing\n")
    (package / "logs" / "thing.py").write_text("def f():\n    from mapcli import runs\n")
    monkeypatch.setattr(mapcli, "__file__", str(package / "__init__.py"))
    monkeypatch.setattr(__import__(__name__), "PACKAGE", package)
    graph = _graph()
    assert graph["mapcli.logs.thing"] == {"mapcli.runs"}
    assert graph["mapcli.runs"] == {"mapcli.logs.thing"}
    assert _layer("mapcli.runs") > _layer("mapcli.logs.thing")

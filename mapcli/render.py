"""Rendering results for people (rich tables on stdout). Only the CLI calls this."""

from __future__ import annotations

from typing import Any

AXES = ("fx", "fy", "fz", "tx", "ty", "tz")


def _table(*columns: str, title: str | None = None) -> Any:
    from rich.table import Table

    table = Table(title=title, title_justify="left", show_edge=False, pad_edge=False)
    for column in columns:
        table.add_column(column, justify="left" if column in ("log", "axis", "what") else "right")
    return table


def demo_fit(console: Any, result: Any) -> None:
    console.print(f"Fitted demo [bold]{result.name}[/bold] from {result.source} into "
                  f"{result.model_dir} ({result.n_steps} steps, {result.elapsed_s:.2f} s)")
    console.print(f"input scaling: t / {result.scaling.t_scale:.4g} s, "
                  f"x / {result.scaling.x_scale:.4g} m")
    table = _table("axis", "theta0", "theta1", "sigma2", "log lik")
    for axis in result.axes:
        table.add_row(axis.axis, f"{axis.theta0:.4g}", f"{axis.theta1:.4g}",
                      f"{axis.sigma2:.4g}", f"{axis.log_likelihood:.1f}")
    console.print(table)


def train_summary(console: Any, summary: Any) -> None:
    console.print(
        f"Trained on {summary.n_success} successes and {summary.n_failure} failures against "
        f"demo [bold]{summary.demo}[/bold], features [bold]{summary.feature_kind}[/bold] "
        f"({summary.elapsed_s:.1f} s)")
    console.print(f"training accuracy:      {summary.train_accuracy:6.1%}")
    console.print(f"leave-one-out accuracy: {summary.loo_accuracy:6.1%}")
    c = summary.loo_confusion
    console.print(f"leave-one-out confusion (rows actual, cols predicted success/failure): "
                  f"success [{c[0, 0]} {c[0, 1]}]  failure [{c[1, 0]} {c[1, 1]}]")
    table = _table("class", *AXES, title="feature means per class")
    for label, means in summary.feature_means.items():
        table.add_row(label, *(f"{v:.4g}" for v in means))
    console.print(table)


class AssessTable:
    """Collects assessments and prints them as one table."""

    def __init__(self, console: Any) -> None:
        self.console = console
        self.rows: list[Any] = []

    def add(self, result: Any) -> None:
        self.rows.append(result)

    def print(self) -> None:
        table = _table("log", "verdict", "p(success)", *AXES, "s")
        for r in self.rows:
            if hasattr(r, "error"):
                table.add_row(r.log, "[bold yellow]ERROR[/bold yellow]", "", *[""] * 6, "")
                continue
            verdict = "[bold green]PASS[/]" if r.verdict == "pass" else "[bold red]FAIL[/]"
            table.add_row(r.log, verdict, f"{r.p_success:.3f}",
                          *(f"{v:.3g}" for v in r.features), f"{r.elapsed_s:.2f}")
        self.console.print(table)
        for r in self.rows:
            for warning in getattr(r, "warnings", ()):
                self.console.print(f"[yellow]warning[/]: {r.log}: {warning}")


def model_info(console: Any, snapshot: Any) -> None:
    m = snapshot.manifest
    console.print(f"[bold]mapcli model[/bold] {snapshot.path}")
    console.print(f"format version {m['format_version']}, made by mapcli {m['mapcli_version']}, "
                  f"created {m.get('created')}, updated {m.get('updated')}")
    table = _table("demo", "steps", "source", "goal from", "fitted")
    for name, demo in sorted(m.get("demos", {}).items()):
        table.add_row(name, str(demo.get("n_steps")), str(demo.get("source", {}).get("path")),
                      str(demo.get("goal_source")), str(demo.get("fitted")))
    console.print(table)
    ingest = m.get("ingest") or {}
    console.print("ingest settings: " + ", ".join(f"{k}={v}" for k, v in sorted(ingest.items())))
    c = snapshot.classifier
    if not c:
        console.print("classifier: none yet (run `mapcli train`)")
        return
    console.print(
        f"classifier: features {c['feature_kind']}, default demo {c['default_demo']}, "
        f"{c['n_success']} successes + {c['n_failure']} failures, leave-one-out accuracy "
        f"{c.get('loo_accuracy', float('nan')):.1%}, trained {c['trained']}")
    console.print("trained against: " + ", ".join(sorted(c.get("trained_against", {}))))

"""Rendering results for people (rich tables on stdout). Only the CLI calls this.

The assess table, fitted to the terminal's width, is :mod:`mapcli.assess_table`."""

from __future__ import annotations

from typing import Any

AXES = ("fx", "fy", "fz", "tx", "ty", "tz")


NUMERIC = {*AXES, "theta0", "theta1", "sigma2", "log lik", "count", "rate Hz", "steps", "seed",
           "paper", "bhattacharyya", "predictive", "envelope", "dtw_1nn"}


def _table(*columns: str, title: str | None = None) -> Any:
    from rich.table import Table

    table = Table(title=title, title_justify="left", show_edge=False, pad_edge=False)
    for column in columns:
        if column in NUMERIC:
            table.add_column(column, justify="right", no_wrap=True)
        else:
            table.add_column(column, justify="left", overflow="fold")
    return table


def demo_fit_line(result: Any) -> str:
    """The one line ``fit-demo --quiet`` prints."""
    return (f"Fitted demo {result.name} from {result.source} into {result.model_dir} "
            f"({result.n_steps} steps, {result.elapsed_s:.2f} s)")
def axes_text(live: Any) -> str:
    """``fx fy fz (tx ty tz constant in the demo, not modelled)``, or the six axes."""
    live = tuple(live)
    dead = [a for a in AXES if a not in live]
    note = f" ({' '.join(dead)} constant in the demo, not modelled)" if dead else ""
    return " ".join(live) + note


def demo_fit(console: Any, result: Any) -> None:
    console.print(demo_fit_line(result), markup=False)
    console.print(f"input scaling: t / {result.scaling.t_scale:.4g} s, "
                  f"x / {result.scaling.x_scale:.4g} m")
    if result.dead_axes:
        console.print(f"axes: {axes_text(a.axis for a in result.axes)}")
    table = _table("axis", "theta0", "theta1", "sigma2", "log lik")
    for axis in result.axes:
        # Hyperparameters span orders of magnitude: one exponent format keeps them aligned.
        table.add_row(axis.axis, f"{axis.theta0:.3e}", f"{axis.theta1:.3e}",
                      f"{axis.sigma2:.3e}", f"{axis.log_likelihood:.1f}")
    console.print(table)


def _trained(summary: Any) -> str:
    if summary.n_failure == 0:
        return (f"Trained on {summary.n_success} successes only (a good-only model: no "
                f"classifier, PASS when like them) against {summary.demos_text}")
    return (f"Trained on {summary.n_success} successes and {summary.n_failure} failures "
            f"against {summary.demos_text}, features {summary.feature_kind}")


def train_line(summary: Any) -> str:
    """The one line ``train --quiet`` prints."""
    return (f"{_trained(summary)}: leave-one-out accuracy {summary.loo_accuracy:.1%}; "
            f"{conformity_text(summary.conformity)}")


def transfer_text(push: str) -> str:
    """How runs of a demo the classifier was not trained against are judged
    (docs/station.md, re-teaching the motion)."""
    return f"judged by where a run ended, its final wrench and its {push.capitalize()} click"


def conformity_text(conformity: Any) -> str:
    """The conformity check in words (a :class:`~mapcli.conformity.Conformity`, or the
    manifest's summary dict; None: no check)."""
    if conformity is None:
        return "no check against the good runs (too few of them)"
    get = conformity.get if isinstance(conformity, dict) else (
        lambda key: getattr(conformity, key))
    return (f"PASS only like the {get('n_runs')} good runs: any feature beyond "
            f"{get('limit'):.1f} sd fails the part, set to fail {get('rate'):.0%} of good parts "
            f"(leave-one-out: {get('held_out_failed')} of {get('n_runs')} good runs failed)")


def choice_text(choice: Any) -> str:
    """``5-fold CV accuracy 87.5 % [69.0, 95.7] (residual 87.5 %, bhattacharyya 80.0 %)``."""
    others = ", ".join(f"{k} {v:.1%}" for k, v in choice["candidates"].items())
    low, high = choice["cv_accuracy_ci95"]
    return (f"{choice['folds']}-fold CV accuracy {choice['cv_accuracy']:.1%} "
            f"[{low:.1%}, {high:.1%}] ({others})")


def _pass_line(threshold: float, max_escape: float | None) -> str:
    if max_escape is None:
        return f"pass line p(success) >= {threshold:.3g}"
    return (f"pass line p(success) >= {threshold:.3g}, set for a held-out escape rate "
            f"<= {max_escape:.1%} (--max-escape)")


def reliability_text(table: Any, brier: float) -> str:
    """``leave-one-out reliability (p(success) bin: mean p -> share of successes [95 %],
    runs): 0-0.2: 0.01 -> 0% [0%, 28%] (10); ...; Brier 0.012``."""
    cells = "; ".join(f"{b.low:.1f}-{b.high:.1f}: {b.mean_p:.2f} -> {b.success_share:.0%} "
                      f"[{b.share_low:.0%}, {b.share_high:.0%}] ({b.n})" for b in table)
    return ("leave-one-out reliability (p(success) bin: mean p -> share of successes "
            f"[95 %], runs): {cells}; Brier {brier:.3f}")


def train_summary(console: Any, summary: Any) -> None:
    console.print(f"{_trained(summary)} ({summary.elapsed_s:.1f} s)", markup=False)
    if summary.choice is not None:
        console.print(f"features chosen by {choice_text(summary.choice.to_dict())}",
                      markup=False)
    console.print(_pass_line(summary.threshold, summary.max_escape), markup=False)
    console.print(f"conformity: {conformity_text(summary.conformity)}", markup=False)
    if summary.push_axis:
        console.print(f"other demos: {transfer_text(summary.push_axis)}", markup=False)
    console.print(f"training accuracy:      {summary.train_accuracy:6.1%}")
    console.print(f"leave-one-out accuracy: {summary.loo_accuracy:6.1%}")
    c = summary.loo_confusion
    console.print(f"leave-one-out confusion (rows actual, cols predicted success/failure): "
                  f"success [{c[0, 0]} {c[0, 1]}]  failure [{c[1, 0]} {c[1, 1]}]")
    if summary.loo_reliability:
        console.print(reliability_text(summary.loo_reliability, summary.loo_brier),
                      markup=False)
    n = len(summary.axes)
    groups = (("residual", "rise", "drop") if summary.feature_kind == "transient"
              else (summary.feature_kind,))
    table = _table("class", "feature", *summary.axes, title="feature means per class")
    for label, means in summary.feature_means.items():
        for g, group in enumerate(groups):  # transient: its residual, rise, drop rows
            table.add_row(label, group, *(f"{v:.3f}" for v in means[g * n:(g + 1) * n]))
    console.print(table)


def _settings_text(ingest: Any) -> str:
    """``samples 100, time base auto, topics by type`` from an ingest settings dict."""
    ingest = ingest or {}
    topics = [f"{role} {ingest[f'{role}_topic']}" for role in ("wrench", "pose", "goal")
              if ingest.get(f"{role}_topic")]
    if ingest.get("pose_tf"):
        topics.append(f"pose from TF {ingest['pose_tf']}")
    return (f"samples {ingest.get('samples', '-')}, time base "
            f"{ingest.get('time_base') or 'auto (header where present)'}, topics "
            f"{', '.join(topics) if topics else 'by type'}")


def model_info(console: Any, snapshot: Any, this_version: str = "") -> None:
    """What a model directory holds, from its manifest alone (nothing is unpickled)."""
    m = snapshot.manifest
    made_by = m.mapcli_version
    note = f" (this is mapcli {this_version})" if this_version and this_version != made_by else ""
    console.print(f"[bold]mapcli model[/bold] {snapshot.path}")
    console.print(f"  made by      mapcli {made_by}{note}, model format {m.format_version}")
    console.print(f"  created      {m.created}")
    console.print(f"  updated      {m.updated}")
    c = m.classifier
    trained_against = dict(c.trained_against) if c else {}
    if not m.demos:
        console.print("[bold]demos[/bold]: none yet (run `mapcli fit-demo`)")
    for name, demo in sorted(m.demos.items()):
        if name not in trained_against:
            state = "not trained against"
        elif trained_against[name] == m.files.get(demo.wrench_model):
            state = "trained against it"
        else:
            state = "[bold red]STALE: re-fitted after training; run `mapcli train`[/]"
        console.print(f"[bold]demo {name}[/bold]")
        console.print(f"  source       {demo.source.get('path')} (sha256 "
                      f"{str(demo.source.get('sha256'))[:12]}…)")
        console.print(f"  steps        {demo.n_steps}, goal from {demo.goal_source}")
        console.print(f"  axes         {axes_text(demo.axes or AXES)}")
        console.print(f"  input scales t / {demo.scaling.get('t_scale', float('nan')):.4g} s, "
                      f"x / {demo.scaling.get('x_scale', float('nan')):.4g} m")
        console.print(f"  ingest       {_settings_text(demo.ingest)}")
        console.print(f"  fitted       {demo.fitted}")
        console.print(f"  classifier   {state}")
    if not c:
        console.print("[bold]classifier[/bold]: none yet (run `mapcli train`)")
        return
    console.print("[bold]classifier[/bold]")
    if c.n_failure == 0:
        console.print("  good-only model: no classifier, a part passes when it looks like "
                      "the good runs (label failed runs and train again to add one)")
    console.print(f"  features {c.feature_kind}, default demo {c.default_demo}")
    if c.feature_choice:
        console.print(f"  chosen by {choice_text(c.feature_choice)}", markup=False)
    console.print(f"  {_pass_line(c.threshold, c.max_escape)}", markup=False)
    console.print(f"  training {c.n_success + c.n_failure} runs: {c.n_success} "
                  f"successes + {c.n_failure} failures")
    console.print(f"  accuracy {c.loo_accuracy:.1%} leave-one-out")
    console.print(f"  variances {_variances_text(c.variance_prior_runs)}", markup=False)
    console.print(f"  conformity {conformity_text(c.conformity)}", markup=False)
    if c.transfer:
        console.print(f"  other demos {transfer_text(str(c.transfer.get('push', '')))}",
                      markup=False)
    for line in click_guard_lines(c.click_guard):
        console.print(f"  {line}", markup=False)
    if c.pose_tf:
        console.print(f"  pose     from TF {c.pose_tf} (train --pose-tf; assess reads logs so)")
    if c.wrench_rate_hz is not None:
        from mapcli.decision import RATE_TOLERANCE

        console.print(f"  wrench   logged at {c.wrench_rate_hz:.4g} Hz (the training runs' median; "
                      f"a run more than {RATE_TOLERANCE:.0%} off is failed for review with "
                      "the transient features)", markup=False)
    console.print(f"  trained  {c.trained} against "
                  f"{', '.join(sorted(trained_against)) or '-'}")


def click_guard_lines(guard: Any) -> list[str]:
    """The click guard as ``info`` shows it (reasons.click_guard_summary's dict; None: a
    model without one)::

        clicks   a drop on Fz (the push) below 0.21 N: failed for review
                 good runs 0.5-0.9 N (10 successes, against demo default)
    """
    if not guard:
        return []
    from mapcli.reasons import DISPLAY

    axis = DISPLAY.get(guard["axis"], guard["axis"])
    unit = "N" if guard["axis"].startswith("f") else "N·m"
    return [f"clicks   a drop on {axis} (the push) below {guard['drop_below']:.3g} {unit}: "
            "failed for review",
            f"         good runs {guard['drop_lo']:.3g}-{guard['drop_hi']:.3g} {unit} "
            f"({guard['n_success']} successes, against demo {guard['demo']})"]


def _variances_text(prior_runs: float | None) -> str:
    """How the classifier's Naive Bayes variances were estimated (mapcli.classifier)."""
    if prior_runs is None:
        return ("maximum likelihood (the seed's; trained by an older mapcli: `mapcli "
                "train` again to use the variance prior)")
    if prior_runs == 0.0:
        return "maximum likelihood (the seed's)"
    runs = "pseudo-run" if prior_runs == 1.0 else "pseudo-runs"
    return f"with a prior of {prior_runs:g} {runs} at the classes' pooled variance"


# --- evaluate -------------------------------------------------------------------

_PROTOCOL_TITLES = {
    "states": "Generalization to start & target states (seed Table II, row 1): stratified "
              "{folds}-fold within each dataset",
    "demos": "Generalization to demonstrations (seed Table II, row 2): trained on the "
             "dataset named, assessed on the task's other datasets",
    "loo": "Leave-one-out over one dataset (seed Table III)",
    "modes": "Unseen failure modes: each failure mode left out of training in turn",
}


def _dealt(protocol: str, shuffle: int | None) -> str:
    """What a protocol's title adds when ``evaluate --shuffle`` dealt its runs."""
    if shuffle is None or protocol not in ("states", "modes"):
        return ""
    return f" (runs dealt in a random order, --shuffle {shuffle})"


_SUMMARY_COLUMNS = ("method", "datasets", "mean accuracy", "pooled accuracy [95% CI]",
                    "balanced", "escape", "false reject", "Brier")


def _pct(value: float) -> str:
    return "-" if value != value else f"{value:.1%}"  # nan != nan


def _eval_rows(report: Any, protocol: str, methods: list[str]) -> list[list[str]]:
    """Per dataset: task, dataset, the seed's number, one accuracy per method."""
    rows = []
    keys = sorted({(s.task, s.dataset) for s in report.scores if s.protocol == protocol})
    for task, dataset in keys:
        seed = report.seed.get(task, {}).get(protocol)
        index = int(dataset.removeprefix("dataset")) - 1 if dataset.startswith("dataset") else 0
        seed_text = f"{seed[index]:.1%}" if seed and 0 <= index < len(seed) else "-"
        cells = []
        for method in methods:
            found = [s for s in report.scores if (s.task, s.dataset, s.protocol, s.method)
                     == (task, dataset, protocol, method)]
            cells.append(_pct(found[0].accuracy) if found else "-")
        rows.append([task, dataset, seed_text, *cells])
    return rows


def _summary_rows(report: Any, protocol: str, methods: list[str]) -> list[list[str]]:
    rows = []
    for method in methods:
        summary = report.summary(protocol, method)
        if summary is None:
            continue
        p = summary.pooled
        rows.append([method, str(summary.n_datasets), _pct(summary.mean_accuracy),
                     f"{_pct(p.accuracy)} [{_pct(p.accuracy_low)}, {_pct(p.accuracy_high)}] "
                     f"of {p.n}" + (f" ({p.n_runs} runs)" if p.n_runs else ""),
                     _pct(p.balanced_accuracy),
                     f"{_pct(p.escape_rate)} ({p.escapes}/{p.n_failure})",
                     f"{_pct(p.false_reject_rate)} ({p.false_rejects}/{p.n_success})",
                     "-" if p.brier != p.brier else f"{p.brier:.3f}"])
    return rows


def _eval_table(*columns: str, title: str, left: int) -> Any:
    """A table whose first ``left`` columns are text and the rest numbers."""
    from rich.table import Table

    table = Table(title=title, title_justify="left", show_edge=False, pad_edge=False)
    for i, column in enumerate(columns):
        table.add_column(column, justify="left" if i < left else "right",
                         overflow="fold" if i < left else "ellipsis", no_wrap=i >= left)
    return table


def evaluation_table(console: Any, report: Any, methods: list[str]) -> None:
    if report.corpus:
        console.print(f"[bold]{report.corpus}[/bold]", markup=True, highlight=False)
    for protocol in report.protocols:
        dealt = _dealt(protocol, report.shuffle)
        table = _eval_table("task", "dataset", "seed", *methods, left=2,
                            title=f"protocol {protocol}{dealt}: accuracy per dataset")
        for row in _eval_rows(report, protocol, methods):
            table.add_row(*row)
        console.print(table)
        summary = _eval_table(*_SUMMARY_COLUMNS, left=1,
                              title=f"protocol {protocol}: summary (pooled over datasets)")
        for row in _summary_rows(report, protocol, methods):
            summary.add_row(*row)
        console.print(summary)
    console.print("mean accuracy, each protocol counted once: " + ", ".join(
        f"{m} {_pct(report.mean_accuracy(m))}" for m in methods), markup=False)


def _standing_text(report: Any, protocol: str) -> str:
    """``mapcli`` against each other method, paired on the same held-out runs: ahead or
    behind when McNemar's exact test says so, else a tie."""
    station = report.summary(protocol, "mapcli")
    if station is None:
        return ""
    groups: dict[str, list[str]] = {"behind": [], "tie": [], "ahead": []}
    for standing in report.standings(protocol):
        o = standing.other
        groups[standing.verdict].append(
            f"`{standing.method}` {_pct(o.accuracy)} [{_pct(o.accuracy_low)}, "
            f"{_pct(o.accuracy_high)}] ({standing.points:+.1f} points, p = "
            f"{standing.p_value:.2g})")
    s = station.pooled
    parts = [f"{label} {', '.join(names)}" for label, names in
             (("behind", groups["behind"]), ("tied with", groups["tie"]),
              ("ahead of", groups["ahead"])) if names]
    return (f"- **{protocol}**: `mapcli` pooled {_pct(s.accuracy)} [{_pct(s.accuracy_low)}, "
            f"{_pct(s.accuracy_high)}] over {s.n} held-out verdicts"
            + (f" of {s.n_runs} runs" if s.n_runs else "") + " (escape rate "
            f"{_pct(s.escape_rate)}, Brier {s.brier:.3f}) is " + "; ".join(parts) + ".")


def _mode_escapes(report: Any, methods: list[str]) -> list[str]:
    """Per held-out failure mode, how many of its failures each method passed."""
    by: dict[tuple[str, str], dict[str, list[int]]] = {}
    for s in report.scores:
        if s.protocol == "modes":
            for mode, (passed, n) in s.escapes_by_mode().items():
                cell = by.setdefault((s.task, mode), {}).setdefault(s.method, [0, 0])
                cell[0] += passed
                cell[1] += n
    if not by:
        return []
    out = ["Failures passed per held-out mode (all datasets of the task):\n",
           "| task | mode | " + " | ".join(methods) + " |", "|---" * (2 + len(methods)) + "|"]
    for (task, mode), cells in sorted(by.items()):
        out.append(f"| {task} | {mode} | " + " | ".join(
            f"{cells[m][0]}/{cells[m][1]}" if m in cells else "-" for m in methods) + " |")
    return [*out, ""]


def evaluation_markdown(report: Any, methods: list[str], command: str) -> str:
    """One section of docs/evaluation.md: headed by the corpus, every table, and where
    ``mapcli`` stands, computed from the numbers."""
    out = [f"## {report.corpus or 'Evaluation'}", ""]
    for protocol in report.protocols:
        title = _PROTOCOL_TITLES[protocol].format(folds=report.folds)
        out.append(f"### {title}{_dealt(protocol, report.shuffle)}\n")
        out.append("| task | dataset | seed | " + " | ".join(methods) + " |")
        out.append("|---" * (3 + len(methods)) + "|")
        out.extend("| " + " | ".join(row) + " |" for row in _eval_rows(report, protocol, methods))
        means = [_pct(report.protocol_mean(protocol, m)) for m in methods]
        out.append("| **mean** | | | " + " | ".join(means) + " |\n")
        out.append("| " + " | ".join(_SUMMARY_COLUMNS) + " |")
        out.append("|---" * len(_SUMMARY_COLUMNS) + "|")
        out.extend("| " + " | ".join(row) + " |"
                   for row in _summary_rows(report, protocol, methods))
        out.append("")
        if protocol == "modes":
            out.extend(_mode_escapes(report, methods))
    if "loo" in report.protocols:
        out.append("### Leave-one-out confusion matrices (rows actual success/failure, "
                   "columns predicted pass/fail)\n")
        out.append("| task | dataset | " + " | ".join(methods) + " |")
        out.append("|---" * (2 + len(methods)) + "|")
        keys = sorted({(s.task, s.dataset) for s in report.scores if s.protocol == "loo"})
        for task, dataset in keys:
            cells = []
            for method in methods:
                found = [s for s in report.scores if (s.task, s.dataset, s.protocol, s.method)
                         == (task, dataset, "loo", method)]
                c = found[0].stats.confusion if found else None
                cells.append(f"[{c[0, 0]} {c[0, 1]}; {c[1, 0]} {c[1, 1]}]" if c is not None
                             else "-")
            out.append(f"| {task} | {dataset} | " + " | ".join(cells) + " |")
        out.append("")
    out.append("### Where mapcli stands (computed from the pooled numbers above)\n")
    out.extend(line for line in (_standing_text(report, p) for p in report.protocols) if line)
    out.append("")
    out.append("Points: `mapcli`'s pooled accuracy less the other method's. Both assess "
               "the same held-out runs, so they are compared pairwise: p is McNemar's exact "
               "test on the runs exactly one of the two got right, and a difference counts "
               "as ahead or behind only when p < 0.05; otherwise it is a tie, whatever its "
               "sign. Pooled intervals and tests treat every held-out verdict as "
               "independent, which flatters `demos` (each run is assessed once per other "
               "dataset of its task).")
    if "majority" in methods and "loo" in report.protocols:
        out.append("Under leave-one-out, holding out a run of a balanced dataset makes the "
                   "other class the training majority, so `majority` is wrong on every "
                   "such run: there, compare with the commoner label's share of the "
                   "dataset (50 % where the classes are balanced).")
    out.append("")
    out.append("Mean accuracy, each protocol that ran counted once: " + ", ".join(
        f"`{m}` {_pct(report.mean_accuracy(m))}" for m in methods) + ".")
    out.append(f"\nThis run: `{command}`")
    return "\n".join(out) + "\n"


def log_info(console: Any, summary: Any) -> None:
    """Like ``ros2 bag info``: the log, its channels, and what ingest would use."""
    console.print(f"[bold]File[/bold]:      {summary.path}")
    console.print(f"[bold]Size[/bold]:      {summary.size:,} bytes   sha256 {summary.sha256[:16]}…")
    console.print(f"[bold]Profile[/bold]:   {summary.profile or '-'}   written by "
                  f"{summary.library or '-'}")
    console.print(f"[bold]Duration[/bold]:  {summary.duration_s:.3f} s   "
                  f"{summary.message_count} messages")
    if summary.damage:
        from mapcli.logs import why_unrecoverable

        too_few = why_unrecoverable(summary, summary.channels)
        use = ("--recover uses them" if too_few is None
               else f"too few to recover a run from: {too_few}")
        console.print(f"[bold red]Damaged[/bold red]:   {summary.damage} "
                      f"({summary.readable} messages readable; {use})")
    table = _table("topic", "type", "encoding", "count", "rate Hz", "kind")
    for c in summary.channels:
        table.add_row(c.topic, c.schema_name or "-", c.message_encoding, str(c.count),
                      f"{c.rate_hz:.1f}" if c.rate_hz else "-", c.kind)
    console.print(table)
    console.print("[bold]ingest would use[/bold]:")
    for pick in (summary.wrench, summary.pose, summary.goal):
        where = pick.topic or "-"
        console.print(f"  {pick.role:<7} {where}  ({pick.reason})")
    goal = {"topic": f"the last message of {summary.goal.topic}",
            "metadata": "the `mapcli` metadata record",
            "none": "the final pose (no goal in the log: pass --goal)"}
    console.print(f"  goal from {goal.get(summary.goal_source, summary.goal_source)}")
    console.print(f"  time base {summary.time_base or '-'} ({summary.time_base_reason})")
    if summary.tf is not None:
        tf_tree(console, summary.tf)


def tf_tree(console: Any, tree: Any) -> None:
    """The TF tree of a log (a :class:`mapcli.logs.tf.TfTree`): one row per edge."""
    table = _table("parent", "child", "kind", "count", "rate Hz", "topics")
    for e in tree.edges:
        table.add_row(e.parent, e.child, "static" if e.static else "dynamic", str(e.count),
                      f"{e.rate_hz:.1f}" if e.rate_hz else "-", ", ".join(e.topics))
    console.print(f"[bold]TF tree[/bold]: {len(tree.frames)} frames, {len(tree.edges)} edges")
    console.print(table)
    one = tree.suggestion()
    leaves = tree.moving_leaves()
    if one is not None:
        console.print(f"  tool pose from TF: --pose-tf {one} (the one moving leaf frame)")
    elif leaves:
        console.print(f"  moving leaf frames: {', '.join(leaves)} (choose with --pose-tf "
                      "PARENT:CHILD)")


# --- assess --labels ------------------------------------------------------------------

_LIMITS = {"min_accuracy": ("accuracy", "--min-accuracy", "is below"),
           "max_escape": ("escape rate", "--max-escape-rate", "is above")}


def _percent(value: float, what: str) -> str:
    return "undefined" if value != value else f"{value:.1%}" + what  # nan != nan


def labels_summary_lines(check: Any, source: str) -> list[str]:
    """The summary ``assess --labels`` prints after the verdict table (a LabelsCheck)."""
    s = check.stats
    missing = f" ({len(check.not_assessed)} more not assessed)" if check.not_assessed else ""
    runs = "1 run" if s.n == 1 else f"{s.n} runs"
    lines = [f"labels check against {source} (threshold {check.threshold:g}): {runs} "
             f"assessed, {s.n_success} success, {s.n_failure} failure{missing}"]
    interval = (f"; Wilson 95 % interval {s.accuracy_low:.1%} to {s.accuracy_high:.1%}"
                if s.n else "")
    lines.append(f"  accuracy           {_percent(s.accuracy, '')}"
                 + (f" ({s.correct} of {s.n}{interval})" if s.n else " (no run assessed)"))
    lines.append(f"  balanced accuracy  {_percent(s.balanced_accuracy, '')}")
    lines.append("  escape rate        " + (
        f"{s.escape_rate:.1%} ({s.escapes} of {s.n_failure} failed parts passed)"
        if s.n_failure else "undefined (no failure run assessed)"))
    lines.append("  false-reject rate  " + (
        f"{s.false_reject_rate:.1%} ({s.false_rejects} of {s.n_success} good parts failed)"
        if s.n_success else "undefined (no success run assessed)"))
    lines.append(f"  disagreements      {len(check.disagreements) or 'none'}")
    lines.extend(f"    {d.log}: labelled {d.label}, verdict {d.verdict.upper()}, "
                 f"p(success) {d.p_success:.3f}" for d in check.disagreements)
    return lines


def labels_check_line(check: Any) -> str:
    """One line: whether the limits hold (exit 0), which failed (1), or why no check (2)."""
    s = check.stats
    values = {"min_accuracy": s.accuracy, "max_escape": s.escape_rate}
    limits = {"min_accuracy": check.min_accuracy, "max_escape": check.max_escape}

    def judged(name: str, verb: str | None = None) -> str:
        what, option, missed = _LIMITS[name]
        verb = verb or missed
        return f"{what} {values[name]:.4g} {verb} {option} {limits[name]:g}"

    if check.not_assessed:
        listed = s.n + len(check.not_assessed)
        return (f"check NOT MADE: {len(check.not_assessed)} of {listed} listed logs could not "
                "be assessed (see the Error lines); fix or remove them and run again")
    if check.unchecked:
        what = {"min_accuracy": "--min-accuracy: no run was assessed",
                "max_escape": "--max-escape-rate: no failure run was assessed"}
        return "check NOT MADE: cannot judge " + "; ".join(what[n] for n in check.unchecked)
    if check.failed:
        return "check FAILED: " + "; ".join(judged(name) for name in check.failed)
    given = [name for name in _LIMITS if limits[name] is not None]
    if not given:
        return ("check: no limits given (--min-accuracy, --max-escape-rate); the exit code says "
                "only whether every log could be assessed")
    verbs = {"min_accuracy": ">=", "max_escape": "<="}
    return "check passed: " + "; ".join(judged(name, verbs[name]) for name in given)

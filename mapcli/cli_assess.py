"""The ``assess`` and ``evaluate`` commands: parse their options, call the library,
render the result (registered on the app by :mod:`mapcli.cli`)."""

# No ``from __future__ import annotations``: see mapcli/cli.py.

import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any, NoReturn, TypeVar

import typer
from typer._click import exceptions as click_errors  # typer >= 0.28 vendors click here

from mapcli.cli_output import (
    Quiet,
    _check_pose_tf,
    _console,
    _fail,
    _info,
    _progress,
    _State,
    _stderr,
)
from mapcli.cli_parsing import (
    AnnotateDir,
    AssessJobs,
    ClusterOpt,
    Jobs,
    ModelDir,
    Recover,
    ReportDir,
    ShipLogs,
    at_least,
    fraction,
    probability,
)
from mapcli.errors import EXIT_TROUBLE, MapcliError, UsageError

EXIT_FAILED = 1
_R = TypeVar("_R")




def assess(
    ctx: typer.Context,
    logs: Annotated[list[Path] | None, typer.Argument(
        metavar="LOG", help="Logs (.mcap / rosbag2 dir) or runs (.npz); not with --labels.",
        show_default=False)] = None,
    model_dir: ModelDir = None,
    demo: Annotated[str | None, typer.Option(
        metavar="NAME", help="Demo to compare against (default: the one trained against).")] = None,
    threshold: Annotated[float | None, typer.Option(
        metavar="P", callback=probability, help="p(success) below which a part fails "
        "(default: the model's pass line, 0.5 unless trained with train --max-escape).")
    ] = None,
    json_lines: Annotated[bool, typer.Option("--json", help="JSON Lines on stdout.")] = False,
    wide: Annotated[bool, typer.Option(
        "--wide", help="Keep the table's per-axis feature columns whatever the terminal's "
        "width (a narrow terminal drops them first; --json always has them).")] = False,
    jobs: AssessJobs = None,
    cluster: ClusterOpt = None,
    ship_logs: ShipLogs = False,
    recover: Recover = False,
    pose_tf: Annotated[str | None, typer.Option(
        metavar="PARENT:CHILD", help="Take the logs' pose from the TF chain PARENT -> CHILD "
        "(default: the model's, from train or fit-demo --pose-tf).")] = None,
    report: ReportDir = None,
    annotate: AnnotateDir = None,
    labels: Annotated[Path | None, typer.Option(
        metavar="FILE", help="Assess the logs of a labels CSV (log,label[,demo]; as for "
        "train) instead of LOG..., then print accuracy, escape rate and every verdict that "
        "disagrees with its label; the exit code is then the check (see above).")] = None,
    min_accuracy: Annotated[float | None, typer.Option(
        metavar="X", callback=fraction,
        help="With --labels: exit 1 when accuracy is below X (a fraction, e.g. 0.9).")] = None,
    max_escape_rate: Annotated[float | None, typer.Option(
        metavar="X", callback=fraction,
        help="With --labels: exit 1 when the escape rate (failed parts passed / failed "
        "parts) is above X (a fraction, e.g. 0.05).")] = None,
    old_max_escape: Annotated[float | None, typer.Option(
        "--max-escape", metavar="X", callback=fraction, hidden=True,
        help="The old name of --max-escape-rate: still works, with a warning.")] = None,
    quiet: Quiet = False,
) -> None:
    """Assess runs: PASS/FAIL and p(success) per log. Exit 0 all pass, 1 any fail, 2 trouble.

    Each result carries its reasons: rises and drops (clicks) unlike the good runs', and
    the axes and time spans where the run left its band (the table's "why" column for a
    FAIL; "reasons" in --json).

    With --report DIR, also writes DIR/<log stem>.png per log: the verdict, the run's six
    wrench axes against their band with the first reason highlighted, and each axis's
    feature against the training runs of each class (a log that cannot be assessed gets an
    ERROR picture). With --json, each line then carries "report": its path.

    With --annotate DIR, also writes DIR/<log stem>.mcap per log, for Foxglove: per
    modelled axis the run's wrench beside its band (lower, mean, upper) on the log's own
    timeline, the verdict and each reason as foxglove.Log messages, and the reasons' spans
    (docs/foxglove.md; a log that cannot be assessed writes none). With --json, each line
    then carries "annotation": its path (null for none).

    With --labels FILE (a CI check of the model on labelled logs), the exit code is the
    check, not the parts: 0 the limits hold (or none given), 1 accuracy below
    --min-accuracy or escape rate above --max-escape-rate, 2 a log could not be assessed or a
    limit cannot be judged. -q leaves out the verdict table; --json ends with one
    {"labels_check": ...} line.

    \b
    Example: mapcli assess -m sample_logs/model --json --report reports run.mcap
    """
    _State.json = json_lines
    try:
        from mapcli.model_store import resolve_model_dir
        from mapcli.station import AssessFailure, assess_logs, load_assessor

        _check_pose_tf(pose_tf)
        max_escape = _escape_limit(max_escape_rate, old_max_escape)
        labelled = _labelled_logs(ctx, logs, labels, min_accuracy, max_escape)
        if old_max_escape is not None:  # station CI scripts of before keep working
            _info("Warning: assess --max-escape is now --max-escape-rate (train's "
                  "--max-escape sets the pass line); the old name still works")
        if labelled is not None:
            logs = [_shown_path(example.path, labels) for example in labelled]
        logs = list(logs or ())  # not empty: _labelled_logs refuses neither LOG nor --labels
        pictures: list[Path] = []
        if report is not None:
            from mapcli import pictures as pictures_mod

            pictures_mod.require_matplotlib()
            names = pictures_mod.report_names(logs)
            folder = pictures_mod.prepare_report_dir(report)
            pictures = [folder / name for name in names]
        annotations: list[Path] = []
        if annotate is not None:
            from mapcli import annotate as annotate_mod

            annotations = annotate_mod.annotation_paths(
                logs, annotate_mod.prepare_annotate_dir(annotate))
        assessor = load_assessor(resolve_model_dir(model_dir), demo=demo, pose_tf=pose_tf)
        line = assessor.threshold if threshold is None else threshold  # what decides
        drawer = (pictures_mod.AssessmentPictures(assessor, line) if report is not None
                  else None)
        annotator = (annotate_mod.Annotator(assessor, line) if annotate is not None
                     else None)
        workers = _connect(cluster, ship_logs)
    except MapcliError as error:
        _fail(error)
    from mapcli.assess_table import AssessTable

    if labelled is not None:
        others = sorted({e.demo for e in labelled if e.demo and e.demo != assessor.demo.name})
        if others:  # assess compares every log with one demo, as `assess LOG...` does
            _info(f"Warning: {labels}: rows name demo {', '.join(others)}; every log is "
                  f"assessed against demo {assessor.demo.name!r} (choose with --demo)")
    results = []
    trouble = False
    quiet_check = labelled is not None and _State.quiet  # -q --labels: the summary only
    table = None if json_lines or quiet_check else AssessTable(_console(), wide=wide)
    with _closing(workers), _progress(len(logs), "assess") as advance:
        for i, result in enumerate(_on_cluster(assess_logs(
                assessor, logs, threshold=threshold, jobs=jobs, recover=recover,
                cluster=workers))):
            results.append(result)
            for warning in getattr(result, "warnings", ()):
                _info(f"Warning: {result.log}: {warning}")
            if isinstance(result, AssessFailure):
                _stderr(f"Error: {result.error}")
            record = result.to_json()
            if drawer is not None:
                try:
                    record["report"] = str(drawer.draw(result, pictures[i]))
                except MapcliError as error:
                    _stderr(f"Error: {error}")
                    record["report_error"] = str(error)
                    trouble = True
            if annotator is not None:
                try:
                    written = annotator.write(result, annotations[i])
                    record["annotation"] = None if written is None else str(written)
                except MapcliError as error:
                    _stderr(f"Error: {error}")
                    record["annotation_error"] = str(error)
                    trouble = True
            if json_lines:
                sys.stdout.write(json.dumps(record) + "\n")
                sys.stdout.flush()
            elif table is not None:
                table.add(result)
            advance()
    if table is not None:
        table.print()
    if drawer is not None and not json_lines:
        _info(f"report: {len(drawer.written)} picture(s) in {report}")
    if annotator is not None and not json_lines:
        _info(f"annotated: {len(annotator.written)} log(s) in {annotate}")
    if labelled is not None:
        _labels_check(labelled, results, labels, line, min_accuracy, max_escape, trouble)
    if trouble or any(isinstance(r, AssessFailure) for r in results):
        raise typer.Exit(EXIT_TROUBLE)
    if any(r.verdict == "fail" for r in results):  # type: ignore[union-attr]
        raise typer.Exit(EXIT_FAILED)


def _connect(address: str | None, ship_logs: bool) -> Any:
    """The cluster of ``--cluster`` (None without it), connected and checked."""
    if address is None:
        if ship_logs:
            raise UsageError("--ship-logs needs --cluster ADDRESS",
                             hint="it sends the logs to a cluster's workers")
        return None
    from mapcli.cluster import connect

    return connect(address, ship_logs=ship_logs)


def _closing(cluster: Any) -> Any:
    from contextlib import nullcontext

    return nullcontext() if cluster is None else cluster


def _on_cluster(results: Iterator[_R]) -> Iterator[_R]:
    """The results; a cluster lost mid-batch ends the command with its one line."""
    try:
        yield from results
    except MapcliError as error:
        _fail(error)


def _escape_limit(rate: float | None, old: float | None) -> float | None:
    """``--max-escape-rate``, or its old name ``--max-escape`` (not both)."""
    if rate is not None and old is not None:
        raise UsageError("--max-escape is the old name of --max-escape-rate",
                         hint="give --max-escape-rate alone")
    return old if rate is None else rate


def _labelled_logs(ctx: Any, logs: list[Path] | None, labels: Path | None,
                   min_accuracy: float | None, max_escape: float | None) -> list[Any] | None:
    """The labelled logs of ``assess --labels`` (None without it), after its usage checks."""
    if labels is None:
        for option, value in (("--min-accuracy", min_accuracy),
                              ("--max-escape-rate", max_escape)):
            if value is not None:
                raise UsageError(f"{option} needs --labels FILE",
                                 hint="the limits hold the verdicts on labelled logs")
        if not logs:  # LOG is optional to click only because --labels can stand in for it
            param = next(p for p in ctx.command.params if p.name == "logs")
            raise click_errors.MissingParameter(ctx=ctx, param=param)
        return None
    if logs:
        raise UsageError("give LOG arguments or --labels FILE, not both",
                         hint="list the logs in the labels file")
    from mapcli.labels import FAILURE, read_labels

    labelled = read_labels(labels)
    if max_escape is not None and not any(e.label == FAILURE for e in labelled):
        raise UsageError("--max-escape-rate cannot be checked: the labels file lists no "
                         "failure runs (the escape rate is failed parts passed / failed parts)",
                         path=labels, hint="add labelled failure runs, or drop --max-escape-rate")
    return labelled


def _shown_path(path: Path, labels: Path | None) -> Path:
    """A labelled log as the user would name it: under the labels file's folder as given
    (``sample_logs/x/rep_01.mcap``), else the absolute path ``read_labels`` resolved."""
    if labels is None:
        return path
    try:
        return labels.parent / path.relative_to(labels.parent.resolve())
    except ValueError:
        return path


def _labels_check(labelled: list[Any], results: list[Any], labels: Any, threshold: float,
                  min_accuracy: float | None, max_escape: float | None,
                  trouble: bool) -> NoReturn:
    """Print the summary of ``assess --labels`` and exit with the check's code."""
    from mapcli import tables
    from mapcli.metrics import check_labels

    check = check_labels([str(r.log) for r in results], [e.label for e in labelled],
                         [None if hasattr(r, "error") else r.p_success for r in results],
                         threshold=threshold, min_accuracy=min_accuracy, max_escape=max_escape)
    verdict = tables.labels_check_line(check)
    if _State.json:
        sys.stdout.write(json.dumps({"labels_check": check.to_json()}) + "\n")
        _stderr(verdict)  # a CI log shows why the job failed without parsing JSON
    else:  # plain lines, never wrapped: a CI log is grepped
        for line in [*tables.labels_summary_lines(check, str(labels)), verdict]:
            sys.stdout.write(line + "\n")
        sys.stdout.flush()
    if not check.made or trouble:
        raise typer.Exit(EXIT_TROUBLE)
    raise typer.Exit(EXIT_FAILED if check.failed else 0)


def evaluate(
    datasets: Annotated[list[Path], typer.Argument(metavar="DATASET",
        help="Dataset folders, each with demo.mcap and labels.csv.")],
    protocol: Annotated[list[str] | None, typer.Option(
        metavar="NAME", help="states, demos, loo or modes (repeatable; default all).")] = None,
    features: Annotated[list[str] | None, typer.Option(
        metavar="KIND", help="Feature kinds to compare beside the mapcli row (repeatable; "
                             "default all).")] = None,
    baselines: Annotated[bool, typer.Option(
        help="Also run the envelope, DTW 1-NN, majority-class and trivial-features "
             "baselines.")] = False,
    folds: Annotated[int, typer.Option(
        metavar="K", callback=at_least(2),
        help="K stratified folds for the states protocol.")] = 5,
    shuffle: Annotated[int | None, typer.Option(
        metavar="SEED", callback=at_least(0),
        help="Deal runs to the states folds and modes splits in a random order drawn "
             "from SEED instead of the labels file's order (runs recorded in a repeating "
             "order of conditions).")] = None,
    corpus: Annotated[str, typer.Option(
        metavar="TEXT", help="What the datasets are: heads the markdown, labels the JSON.")] = "",
    json_lines: Annotated[bool, typer.Option("--json", help="JSON Lines on stdout.")] = False,
    markdown: Annotated[bool, typer.Option(help="Markdown tables on stdout.")] = False,
    cache: Annotated[Path | None, typer.Option(
        metavar="DIR", help="Folder caching per-run features across invocations.")] = None,
    failures: Annotated[int | None, typer.Option(
        metavar="K", callback=at_least(1),
        help="Keep every success but only the first K failures of each dataset: how a "
             "station with few labelled failed parts does.")] = None,
    jobs: Jobs = None,
    cluster: ClusterOpt = None,
    ship_logs: ShipLogs = False,
    quiet: Quiet = False,
) -> None:
    """Measure accuracy per dataset, protocol and feature kind, beside the seed's numbers.

    Every row is held out: states is stratified K-fold within a dataset, loo
    leave-one-out, demos trains on one dataset and assesses the task's others. The
    mapcli row is exactly what fit-demo, train and assess do with their defaults.
    Per protocol a summary gives each method's mean accuracy, pooled accuracy with
    its Wilson 95 % interval, balanced accuracy, escape and false-reject rates and
    Brier score; --json writes one line per row ("record": "score") and per summary.

    \b
    Example: mapcli evaluate sample_logs/screwing/dataset* --baselines --cache .mapcli-cache
    """
    _State.json = json_lines
    try:
        from mapcli.evaluation import (
            PROTOCOLS,
            EvaluationTables,
            available_methods,
            featurize,
            few_failures,
            load_dataset,
            method_names,
        )
        from mapcli.evaluation import evaluate as run_protocols
        from mapcli.features import FEATURE_KINDS, check_feature_kind

        protocols = protocol or list(PROTOCOLS)
        kinds = features or list(FEATURE_KINDS)
        for name in protocols:
            if name not in PROTOCOLS:
                raise UsageError(f"unknown protocol {name!r}",
                                 hint="use states, demos, loo or modes")
        for name in kinds:
            check_feature_kind(name)
        methods, skipped = available_methods(method_names(kinds, baselines))
        for row in skipped:
            _stderr(f"Note: the {row.split(' ')[0]} row is skipped: it needs an optional "
                    f"extra, {row.split(' ', 1)[1].strip('()')}")
        loaded = [load_dataset(d) for d in datasets]
        if failures is not None:
            loaded = [few_failures(d, failures) for d in loaded]
        total = sum(len(d.logs) for d in loaded)
        with _closing(_connect(cluster, ship_logs)) as workers, \
                _progress(total, "fitting runs") as advance:
            data = [featurize(d, jobs=jobs, cache=cache, progress=advance, cluster=workers)
                    for d in loaded]
        results = EvaluationTables(run_protocols(data, protocols=protocols, methods=methods,
                                                 folds=folds, shuffle=shuffle),
                                   corpus=corpus, folds=folds, shuffle=shuffle)
    except MapcliError as error:
        _fail(error)
    from mapcli import tables

    if json_lines:
        records = [r.to_json() for r in results.scores] + [r.to_json() for r in results.summaries]
        for record in records:
            sys.stdout.write(json.dumps({"corpus": corpus, **record}) + "\n")
    elif markdown:
        command = "mapcli evaluate " + " ".join(sys.argv[2:])
        sys.stdout.write(tables.evaluation_markdown(results, methods, command))
    else:
        tables.evaluation_table(_console(), results, methods)



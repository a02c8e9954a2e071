"""Write docs/evaluation.md from `mapcli evaluate --baselines` runs, one per corpus.

    python benchmarks/evaluation_page.py sample_logs SEED1_DIR HIRO_DIR \\
        --tuning-seed 2 SEED2_DIR --tuning-seed 3 SEED3_DIR \\
        --cache /tmp/mapcli-eval-cache --out docs/evaluation.md

* ``sample_logs``: the shipped sample logs (``mapcli simulate sample_logs --seed 0``),
  reported; and again with every success but only :data:`FEW_FAILURES` failures a
  dataset (``evaluate --failures``), as a station with few labelled failed parts has;
* ``SEED1_DIR``: ``mapcli simulate SEED1_DIR --seed 1``, the tuning seed: constants and
  defaults are chosen there and it is shown as such, not as a result;
* ``SEEDn_DIR`` (``--tuning-seed n DIR``, optional, repeatable): ``mapcli simulate DIR
  --seed n``, more tuning corpora, shown as such;
* ``HIRO_DIR``: the real HIRO snap-fit logs converted by ``benchmarks/hiro_to_mcap.py``
  (HIRO_SA_DATA by Hongmin Wu et al., ODbL), reported.

Each root holds ``TASK/datasetN`` folders (demo.mcap + labels.csv). Each corpus is
evaluated once, in this process, by the same library calls as ``mapcli evaluate``
(``featurize``, ``evaluate``, ``tables.evaluation_markdown``) with a feature cache per
corpus under ``--cache``; the page shows the equivalent command. ``states`` is also run
dealt by the ``--shuffle`` seeds :data:`DEALS` for the rows :data:`DEAL_METHODS`.
``--task`` (repeatable) keeps only the named tasks, for a quick check of this script.
Nothing of the data is written anywhere but the cache and the page.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mapcli import tables
from mapcli.classifier import VARIANCE_PRIOR_RUNS
from mapcli.evaluation import (
    BASELINES,
    GOOD_ONLY,
    STATION,
    EvaluationTables,
    available_methods,
    evaluate,
    featurize,
    few_failures,
    load_dataset,
    mcnemar_p,
    method_names,
)
from mapcli.features import DEFAULT_FEATURE_KIND, FEATURE_KINDS
from mapcli.labels import FAILURE
from mapcli.validation import ASSESS_THRESHOLD

DEALS = (1, 2, 3, 4, 5)
"""The ``evaluate --shuffle`` seeds of the page's ``states`` under random deals: the file
order's round-robin deal holds out a condition that recurs every K runs in one fold (HIRO's
dataset2, docs/method.md), so ``states`` is shown dealt these ways too."""

DEAL_METHODS = (STATION, GOOD_ONLY, "trivial")
"""The rows shown under random deals (the cheap ones; the full tables keep file order)."""

FEW_FAILURES = 4
"""The sample logs are shown again with every success and only this many failures a
dataset (of 10; HIRO's datasets have 6): a real station labels few failed parts. An
evaluation setting, not a model constant: nothing is chosen on it."""


@dataclass(frozen=True)
class Corpus:
    key: str
    label: str
    root: Path
    reported: bool
    failures: int | None = None  # evaluate --failures K: every success, K failures a dataset
    cache_key: str = ""          # the feature cache's folder name (default: from ``key``)


def _datasets(root: Path, tasks: list[str] | None) -> list[Path]:
    found = sorted(p for p in root.glob("*/dataset*") if (p / "labels.csv").is_file())
    return [p for p in found if not tasks or p.parent.name in tasks]


def _command(datasets: list[Path], root: Path, label: str, cache: Path,
             failures: int | None = None) -> str:
    tasks = sorted({p.parent.name for p in datasets})
    where = f"{root}/*/dataset*" if len(tasks) > 1 else f"{root}/{tasks[0]}/dataset*"
    few = "" if failures is None else f" --failures {failures}"
    return (f"mapcli evaluate {where} --baselines{few} --markdown --corpus '{label}' "
            f"--cache {cache}")


def _pooled(report: EvaluationTables, protocol: str, method: str) -> str:
    summary = report.summary(protocol, method)
    if summary is None:
        return "-"
    p = summary.pooled
    return f"{p.accuracy:.1%} [{p.accuracy_low:.1%}, {p.accuracy_high:.1%}]"


def _errors(report: EvaluationTables, protocol: str, method: str) -> str:
    summary = report.summary(protocol, method)
    if summary is None:
        return "-"
    (_, rejected), (escaped, _) = summary.pooled.confusion
    return f"{escaped}/{summary.pooled.n_failure}, {rejected}/{summary.pooled.n_success}"


def _per_protocol(reports: list[tuple[Corpus, EvaluationTables]], methods: list[str],
                  cell: Callable[[EvaluationTables, str, str], str]) -> list[str]:
    """A markdown table with a row per corpus and protocol and a ``cell`` per method."""
    out = ["| corpus | protocol | " + " | ".join(f"`{m}`" for m in methods) + " |",
           "|---" * (2 + len(methods)) + "|"]
    for corpus, report in reports:
        for protocol in report.protocols:
            out.append(f"| {corpus.key} | {protocol} | "
                       + " | ".join(cell(report, protocol, m) for m in methods) + " |")
    return out


def _escapes(reports: list[tuple[Corpus, EvaluationTables]], methods: list[str]) -> list[str]:
    out = ["## Escapes and false rejects (failed parts passed / failed parts, good parts "
           "failed / good parts)", "",
           "`modes` leaves each failure mode out of training in turn: the failures a station "
           "never labelled. In `demos` each run is assessed against two other datasets' "
           "models, so its counts are of assessments, not of runs (twice the runs); its "
           "intervals and McNemar p count runs.", "",
           *_per_protocol(reports, methods, _errors), ""]
    out.append("Unseen failures, paired (`modes`, the same failed runs): the failures only "
               "`mapcli` stopped against those only the other method stopped, and McNemar's "
               "exact p.")
    out.append("")
    for corpus, report in reports:
        if "modes" not in report.protocols:
            continue
        pairs = [f"`{m}` {a}:{b} (p = {mcnemar_p(a, b):.2g})" for m in methods[1:]
                 for a, b in [_caught_pairs(report, m)] if a + b]
        out.append(f"- {corpus.key}: " + "; ".join(pairs) + ".")
    out.append("")
    return out


def _caught_pairs(report: EvaluationTables, method: str) -> tuple[int, int]:
    """In ``modes``: failures ``mapcli`` failed and ``method`` passed, and the reverse."""
    def caught(name: str) -> np.ndarray:
        rows = sorted((s for s in report.scores if (s.protocol, s.method) == ("modes", name)),
                      key=lambda s: (s.task, s.dataset))
        if not rows:
            return np.zeros(0, dtype=bool)
        return np.concatenate([(s.p_success < ASSESS_THRESHOLD)[
            np.array([label == FAILURE for label in s.labels])] for s in rows])

    mine, theirs = caught(STATION), caught(method)
    if mine.shape != theirs.shape:
        return 0, 0
    return int(np.sum(mine & ~theirs)), int(np.sum(theirs & ~mine))


def _headline(reports: list[tuple[Corpus, EvaluationTables]]) -> list[str]:
    methods = [STATION, GOOD_ONLY, *BASELINES]
    out = ["## Headline: `mapcli` against the baselines (pooled accuracy [Wilson 95 %])", "",
           *_per_protocol(reports, methods, _pooled), ""]
    for corpus, report in reports:
        if not corpus.reported:
            continue
        for protocol in report.protocols:
            named = {verdict: [f"`{s.method}` ({s.points:+.1f}, p = {s.p_value:.2g})"
                               for s in report.standings(protocol)
                               if s.method in BASELINES and s.verdict == verdict]
                     for verdict in ("behind", "tie", "ahead")}
            parts = [f"{word} {', '.join(named[verdict])}" for word, verdict in
                     (("behind", "behind"), ("tied with", "tie"),
                      ("ahead of", "ahead")) if named[verdict]]
            out.append(f"- {corpus.key}, {protocol}: `mapcli` is {'; '.join(parts)}.")
    out.append("")
    out.append("In brackets: `mapcli`'s pooled accuracy less the baseline's, in points, and "
               "McNemar's exact p on the same held-out runs; \"tied\": p >= 0.05, whatever "
               "the sign. In `demos` every run is assessed once by each other dataset's "
               "model: there the intervals and McNemar's p count runs, not verdicts, as if a "
               "run's verdicts agreed (the cautious reading).")
    out.append("")
    return out + _escapes(reports, methods)


def _accuracy(report: EvaluationTables, protocol: str, method: str) -> float | None:
    summary = report.summary(protocol, method)
    return None if summary is None else summary.pooled.accuracy


def _deals(dealt: list[tuple[Corpus, dict[int | None, EvaluationTables]]]) -> list[str]:
    """The ``states`` table under random deals: per corpus and row, the pooled accuracy
    on the file-order deal and on each ``--shuffle`` seed, and their mean."""
    out = ["## `states` under random deals (`mapcli evaluate --protocol states --shuffle S`)",
           "", "The tables below deal each class's runs to the folds round robin in the "
           "labels file's order; a condition that recurs every 5th run then sits in one "
           "fold. Here each corpus is also dealt by seeded random orders (pooled accuracy; "
           "mean over the seeds):", "",
           "| corpus | method | file order | " + " | ".join(f"S = {d}" for d in DEALS)
           + " | mean of S |", "|---" * (4 + len(DEALS)) + "|"]
    for corpus, by_deal in dealt:
        for method in DEAL_METHODS:
            first = _accuracy(by_deal[None], "states", method)
            shuffled = [a for d in DEALS if (a := _accuracy(by_deal[d], "states", method))
                        is not None]
            if first is None or len(shuffled) != len(DEALS):
                continue
            out.append(f"| {corpus.key} | `{method}` | {first:.1%} | "
                       + " | ".join(f"{a:.1%}" for a in shuffled)
                       + f" | {sum(shuffled) / len(shuffled):.1%} |")
    return [*out, ""]


def _hiro_note(report: EvaluationTables) -> list[str]:
    lines = ["The HIRO logs are real: HIRO_SA_DATA by Hongmin Wu, Juan Rojas and colleagues "
             "(github.com/HongminWu/HIRO_SA_DATA, Open Database License 1.0), HIRO's right "
             "arm snapping a camera part into its housing, converted to ROS 2 MCAP by "
             "`benchmarks/hiro_to_mcap.py` (never committed). **The successes were recorded "
             "in 2012 and the failures in 2016**, so anything that changed between the two "
             "sessions (sensor offset, controller timeout, run length) separates the labels "
             "without saying anything about the snap. The data has no commanded goal: the "
             "converter takes it as the mean final pose of the labelled successes, held-out "
             "ones included, so every method's goal-relative pose has seen the labels of "
             "the runs it assesses."]
    scores = []
    for protocol in report.protocols:
        trivial = report.summary(protocol, "trivial")
        station = report.summary(protocol, STATION)
        if trivial is not None and station is not None:
            scores.append(f"{protocol} {_pooled(report, protocol, 'trivial')} "
                          f"(`mapcli` {_pooled(report, protocol, STATION)})")
    if scores:
        lines.append(f"The `trivial` baseline (run duration and peak |wrench| per axis, same "
                     f"Naive Bayes) scores {'; '.join(scores)}: where it is as good as "
                     "`mapcli`, these logs cannot show that `mapcli` learned the task "
                     "rather than the recording session.")
    return [" ".join(lines), ""]


INTRO = """# Evaluation

Generated by `benchmarks/evaluation_page.py` from {runs} `mapcli evaluate --baselines` runs
(the command of each is under its section). Every number is held out: no run is assessed by
a model that saw it.

Corpora:

- **{sample}**: the shipped `sample_logs`, synthetic: written by mapcli's committed, seeded
  generator (`mapcli simulate sample_logs --seed 0`, see [sample_logs.md](sample_logs.md)),
  which follows the seed paper's five setups and failure modes but is not the seed's data.
  They say how mapcli behaves on these simulations, not how it will do on a real station.
  Reported.
- {tuning}: `mapcli simulate DIR --seed N`, the same generator with other seeds. Every
  constant and default is to be chosen on these (seeds 2 and 3 were added for the
  variance prior; the earlier choices were made on seed 1), never on the reported
  corpora; they are shown so that the choices can be checked, not as results. The
  exceptions, each a choice made or kept after a reported corpus had been seen:
  `PREDICTIVE_JITTER` (the `predictive` kind's jitter) was picked on the sample logs'
  leave-one-out (docs/performance.md); the Student-t Naive Bayes was reverted after its
  HIRO and sample-log rows were seen; the click guard's two tied choices were settled
  after its HIRO `demos` row; the conformity check's HIRO cost (states 98.2 -> 85.5 %)
  was seen after its limit was chosen on seeds 1-3 and left as it was (docs/method.md:
  dataset2 repeats a condition every fifth run, which the file-order deal puts in one
  fold; on random deals, `--shuffle 1-10`, HIRO states is 96.4 % on average).
- **{few}**: the same sample logs with every success but only the first {k} failures
  of each dataset (`mapcli evaluate --failures {k}`): a real station has far more good
  parts than labelled failed ones, and the balanced datasets above do not show what that
  costs. Reported; nothing was chosen on it. With 4 failures against 10 successes a
  method that passes everything scores 71 %: there, read the balanced accuracy and the
  escape rate of its section, not the headline's accuracy.
- **{hiro}**: real robot logs (HIRO_SA_DATA, ODbL; see its section). Reported.

Methods (rows): **`mapcli`** is exactly what `fit-demo` + `train` + `assess` do with their
shipped defaults, including the choice `train` makes by itself: `--features auto` keeps
the `{default}` features unless 5-fold cross-validation on the training split favours
another label-free kind by at least 3 runs (`mapcli/decision.py`); Gaussian Naive Bayes
with the station's variance prior (each class's variances pulled towards the pooled ones by
{prior:g} pseudo-run(s), `mapcli/classifier.py`; chosen on tuning seeds 1-3, see its notes for
the order of events); pass line 0.5, and the checks of `mapcli/verdict.py` that `assess`
composes: conformity to the training successes (a run unlike them fails; only for runs
against a demo the successes were recorded against; `mapcli/conformity.py`, limit at 2 %
false rejects chosen on tuning seeds 1-3) and the click check (a drop on the push axis,
the snap, far weaker than every training success's, relative to its demo's, fails; chosen
on tuning seeds 1-3; `station_predict` there): the
row every claim is about; the p(success) it is scored on (Brier) is the one `assess`
reports. **`good_only`** is the same trained on each split's successes alone (a station
with no labelled failures: conformity and clicks, no classifier; pass/fail, no Brier).
The click guard's two tied design choices (weaker clicks only, range relative to the
demo) were settled after its HIRO `demos` row had been seen: that row is not a clean
held-out test of them ([method.md](method.md#reasons-and-the-click-guard-measured-mapclireasonspy)).
The wrench-rate guard of `assess` (with `transient` features, a run logged more than
10 % off the training runs' rate is failed for review) is applied too but cannot fire
here: every log of a corpus is at one rate (250 Hz sample and tuning logs, 200 Hz HIRO;
`python 804a9ed:benchmarks/research_wrench_rate.py`). `paper`, `bhattacharyya`,
`predictive`, `residual`, `transient` and `band` are the feature kinds, each forced, with the same
classifier ([method.md](method.md)), except that `paper`, the seed's method, keeps the seed's
maximum-likelihood variances. Baselines (`mapcli/baselines.py`): `envelope` (a
per-step min/max band of the successful training runs' wrench with a margin fitted on the
training runs), `dtw_1nn` (DTW nearest neighbour on the wrench), `majority` (the training
split's commoner label; p(success) = its success fraction) and `trivial` (run duration and
peak |wrench| per axis with the seed's maximum-likelihood Naive Bayes: it exposes confounds;
with the station's prior it scored lower on `loo` on tuning seeds 1-3 and on `states` and
`demos` on two of the three, `804a9ed:benchmarks/research_classifier.py`). All methods see the
same DTW-aligned runs and the same splits; `mapcli` and the feature kinds' `transient` also
read what alignment does not change (the logged wrench's largest sample-to-sample rises and
drops, the run's own duration and its DTW mismatch with the demo). The default feature
kind was not chosen by these tables.

Protocols, each counted once in every mean: `states` is stratified {folds}-fold
cross-validation within a dataset (seed Table II, row 1; each class's runs dealt to the
folds round robin in the labels file's order, `--shuffle SEED` for a seeded random order);
`demos` trains on one dataset and
assesses the task's other datasets, each against its own demo (Table II, row 2); `loo` is
leave-one-out within a dataset (Table III); `modes` leaves one failure mode out (per mode:
train on the other modes' failures and two thirds of the successes, assess that mode's
failures and the other third; datasets whose failures name fewer than two modes are left
out, so HIRO has none). The seed's column is the paper's published
accuracy on its own KUKA iiwa recordings. Per protocol, a summary pools the datasets (their
confusions summed): accuracy with its Wilson 95 % interval, balanced accuracy, escape rate
(failed parts passed / failed parts), false-reject rate and the Brier score of p(success)
(none for `envelope` and `dtw_1nn`, which give no probability).

Regenerate: `python benchmarks/evaluation_page.py sample_logs SEED1_DIR HIRO_DIR
--tuning-seed 2 SEED2_DIR --tuning-seed 3 SEED3_DIR --cache DIR` (`SEEDn_DIR` from `mapcli
simulate SEEDn_DIR --seed n`, `HIRO_DIR` from `benchmarks/hiro_to_mcap.py`), in an
environment with `pip install -e '.[baselines]'` (the `minirocket` row; aeon 1.6 brings
numpy 2.3); several minutes per corpus on 2 cores, seconds with a warm cache.

"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sample_root", type=Path)
    parser.add_argument("tuning_root", type=Path)
    parser.add_argument("hiro_root", type=Path)
    parser.add_argument("--tuning-seed", nargs=2, action="append", default=[],
                        metavar=("SEED", "DIR"),
                        help="another tuning corpus, from mapcli simulate DIR --seed SEED")
    parser.add_argument("--cache", type=Path, required=True, help="feature cache root")
    parser.add_argument("--out", type=Path, default=Path("docs/evaluation.md"))
    parser.add_argument("--task", action="append", help="keep only this task (repeatable)")
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=None)
    args = parser.parse_args(argv)
    corpora = [
        Corpus("sample logs", "sample logs, seed 0 (synthetic, reported)", args.sample_root,
               True),
        Corpus(f"sample logs, {FEW_FAILURES} failures a dataset",
               f"sample logs, seed 0, every success and only {FEW_FAILURES} failures a "
               "dataset (synthetic, reported)", args.sample_root, True,
               failures=FEW_FAILURES, cache_key="sample logs"),
        Corpus("tuning seed 1", "tuning seed 1 (mapcli simulate --seed 1, synthetic): "
               "constants and defaults are chosen here, not reported as results",
               args.tuning_root, False),
        *(Corpus(f"tuning seed {seed}", f"tuning seed {seed} (mapcli simulate --seed {seed}, "
                 "synthetic): constants and defaults are chosen here, not reported as "
                 "results", Path(root), False) for seed, root in args.tuning_seed),
        Corpus("HIRO snap-fit", "real HIRO snap-fit logs (HIRO_SA_DATA, ODbL; reported)",
               args.hiro_root, True),
    ]
    methods, skipped = available_methods(method_names(FEATURE_KINDS, True))
    if skipped:
        raise SystemExit(f"the page needs every baseline; missing: {', '.join(skipped)}")
    reports: list[tuple[Corpus, EvaluationTables]] = []
    dealt: list[tuple[Corpus, dict[int | None, EvaluationTables]]] = []
    sections: list[str] = []
    for corpus in corpora:
        folders = _datasets(corpus.root, args.task)
        if not folders:
            print(f"Error: no TASK/datasetN folders with labels.csv under {corpus.root}"
                  + (f" for tasks {', '.join(args.task)}" if args.task else ""),
                  file=sys.stderr)
            return 2
        cache = args.cache / (corpus.cache_key or corpus.key).replace(" ", "-")
        print(f"{corpus.key}: {len(folders)} datasets", file=sys.stderr)
        loaded = [load_dataset(f) for f in folders]
        if corpus.failures is not None:
            loaded = [few_failures(d, corpus.failures) for d in loaded]
        data = [featurize(d, jobs=args.jobs, cache=cache) for d in loaded]
        report = EvaluationTables(evaluate(data, methods=methods, folds=args.folds),
                                  corpus=corpus.label, folds=args.folds)
        reports.append((corpus, report))
        dealt.append((corpus, {None: report, **{
            seed: EvaluationTables(evaluate(data, protocols=("states",), methods=DEAL_METHODS,
                                            folds=args.folds, shuffle=seed), folds=args.folds)
            for seed in DEALS}}))
        text = tables.evaluation_markdown(
            report, methods, _command(folders, corpus.root, corpus.label, cache,
                                      corpus.failures))
        if corpus.key.startswith("HIRO"):
            head, rest = text.split("\n", 1)
            text = head + "\n\n" + "\n".join(_hiro_note(report)) + rest
        sections.append(text)
    tuning = " and ".join(f"**{c.key}**" for c in corpora if not c.reported)
    intro = INTRO.format(sample=corpora[0].key, tuning=tuning, hiro=corpora[-1].key,
                         few=corpora[1].key, k=FEW_FAILURES,
                         runs=len(corpora), default=DEFAULT_FEATURE_KIND, folds=args.folds,
                         prior=VARIANCE_PRIOR_RUNS)
    page = (intro + "\n".join(_headline(reports)) + "\n" + "\n".join(_deals(dealt)) + "\n"
            + "\n".join(sections))
    args.out.write_text(page)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""mapcli: Movement Assessment Primitives for force-interaction skills.

The package reads as the pipeline: log -> run -> model -> features -> verdict ->
station -> CLI (docs/architecture.md). Every module:

  log
    logs/         read MCAP / rosbag2 logs: container (summary, scan, damage), topics
                  (channel kinds, selection), decoding (ROS 1 / ROS 2 / JSON decoders
                  and the fast CDR path), streams (checks, time base, goal),
                  definitions (the ROS message texts shared with the simulator and
                  the test writers); ``read_log`` and ``inspect_log`` are its face
    geometry      quaternion helpers (x y z w)
    numbers       numeric helpers of the per-part path that import nothing (median)
  run
    runs          a normalized, goal-relative run and its ``RunMeta`` record
    run_files     a run as an npz file and back: the one door run files come in by
    alignment     DTW-align a run onto a reference run's time steps
    ingest        ``IngestSettings``, ``ingest`` (log -> run), ``prepare_run`` (log or
                  npz -> run aligned to a demo): the step every command shares
  model
    model/        one Gaussian Process per wrench axis (seed eqs. 1-4): kernel, gp
                  (fit, predict, to/from dict), the optimiser, numerics (Cholesky,
                  log-det, BLAS control)
  features and verdict
    features      similarity features between two sets of GPs (seed eqs. 5-6)
    band          the training successes' residual band (the ``band`` kind)
    classifier    Gaussian Naive Bayes on the features (seed eqs. 7-8), variance prior
    decision      what train chooses: the kind, the pass line; the rate rule
    conformity    does the run look like the good runs: evidence, score, limit, reason
    outcome       how a run ended (distance to the goal, final wrench): the transfer
                  classifier that judges runs of another demo
    reasons       why a run failed: spans outside the band, clicks unlike the good runs'
    verdict       the verdict as one composition of checks (rate, clicks, conformity)
                  for train, assess and evaluate
    metrics       verdict statistics: Wilson intervals, escape rate, Brier, reliability
    validation    cross-validation, leave-one-out and confusion, for train and evaluate
    labels        the labels CSV of a training set
    baselines     the envelope check and DTW 1-NN a QA engineer would try instead
  station
    model_store   the model directory: ``Manifest`` record, hashes, atomic writes, lock
    safe_joblib   the restricted loader: a model file never runs code
    demos         a fitted demo: its record, stored form, and features against it
    station/      fit-demo, train and assess as library calls: demo_fit, kinds (what is
                  read of a run against a demo), training, assessor (the loaded model and
                  its verdict on a run), loading (the one door a model file is read
                  through), batch (many logs)
    pool          forked worker processes for a batch of logs (Linux)
    cluster       per-log work on a Dask cluster's workers (``--cluster``, mapcli[cluster])
    corpus        the datasets evaluate reads, and each run fitted once (cached on disk)
    evaluation    ``mapcli evaluate``: the seed's protocols over featurized datasets
  CLI and presentation
    cli           the thin command-line layer over all of the above: the app and the
                  commands ingest, info, fit-demo, train, simulate
    cli_assess    the assess and evaluate commands
    cli_output    what the command line prints and how it exits (the only printer)
    cli_parsing   how the command line parses: shared options, one-line usage errors
    tables        terminal tables and Markdown of results
    assess_table  the assess table, fitted to the terminal's width (names, why sentences)
    pictures      report pictures (PNG) for a QA station screen: their face
    picture_parts   the parts the pictures share: colours, the view of an assessment
    assess_picture  the assessment picture of one log
    picture_words   what the assessment picture says, computed from what it draws
    train_picture   the training picture
    annotate      annotated logs (MCAP) for Foxglove: the band, the verdict, the reasons
    errors        the errors the library raises; each composes its one-line message
    sim/          the seeded simulator behind ``mapcli simulate`` (sample logs)

The Python API (docs/api.md) is what ``__all__`` lists: ``load_model`` (a trained
model directory, verified), its ``Model.assess`` (a log) and ``Model.assess_run`` (a
run in memory), the ``Assessment`` they return and ``MapcliError``, the base of every
error they raise. They are the functions ``mapcli assess`` calls, imported on first
use, so ``import mapcli`` stays as light as ``mapcli --help`` needs.
"""

from __future__ import annotations

import importlib

TYPE_CHECKING = False  # not typing's: importing typing would double `import mapcli`'s time

__version__ = "0.1.0"
__all__ = ["Assessment", "MapcliError", "Model", "load_model"]

if TYPE_CHECKING:
    from typing import Any

    from mapcli.errors import MapcliError
    from mapcli.station import Assessment
    from mapcli.station import Assessor as Model
    from mapcli.station import load_assessor as load_model

# name -> (module, attribute): resolved by __getattr__ on first use (PEP 562)
_EXPORTS = {"Assessment": ("mapcli.station", "Assessment"),
            "MapcliError": ("mapcli.errors", "MapcliError"),
            "Model": ("mapcli.station", "Assessor"),
            "load_model": ("mapcli.station", "load_assessor")}


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'mapcli' has no attribute {name!r}")
    module, attribute = _EXPORTS[name]
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])

import sys, pickle, numpy as np, collections
import mapcli.verdict as V
import mapcli.reasons as R
from mapcli.outcome import TRANSFER_CLICK_MARGIN
from mapcli.evaluation import evaluate
C = pickle.load(open("/work/research/corp_all.pkl", "rb"))
orig = R.weak_click
def push_weak(good, transients, mp=0.5):
    if good.n_success < R.CLICK_GUARD_MIN_GOOD: return None
    lo, hi, factor = R._range_factors(good, mp, R.TRANSIENT_MIN_FACTOR)
    v = np.asarray(transients, float)
    if v[1, 2] * factor[1, 2] < lo[1, 2]:
        return R.TransientReason(good.axes[2], "drop", "below", float(v[1, 2]), float(good.lo[1, 2]), float(good.hi[1, 2]), 1.0)
for cfg in ("shipped", "push"):
    if cfg == "push":
        V.weak_click = lambda g, t, margin=1.5: orig(g, t, margin=margin) if margin == TRANSFER_CLICK_MARGIN else push_weak(g, t)
    tot = collections.defaultdict(lambda: np.zeros(4, int))
    for c in sys.argv[1].split(","):
        scores = evaluate(C[c], protocols=tuple(sys.argv[2].split(",")), methods=("mapcli",))
        for s in scores:
            tot[(s.protocol, s.task)] += [s.stats.confusion[1][0], s.stats.confusion[1].sum(), s.stats.confusion[0][1], s.stats.confusion[0].sum()]
    for k, v in sorted(tot.items()): print(cfg, k, f"esc {v[0]}/{v[1]} fr {v[2]}/{v[3]}")

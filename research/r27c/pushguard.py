"""Within the station, the shipped click guard (every axis) at margin ALL, and a second
guard on the push axis alone (fz, index 2) at margin MP, on rows (rise,drop / drop).
Against another demo (margin TRANSFER_CLICK_MARGIN) unchanged.
Usage: python pushguard.py CORPORA ALL,ALL MP,MP,... [drop|both]"""
import sys, pickle, numpy as np
import mapcli.verdict as V
import mapcli.reasons as R
from mapcli.outcome import TRANSFER_CLICK_MARGIN
from mapcli.evaluation import evaluate
C = pickle.load(open("/work/research/corp_all.pkl", "rb"))
orig = R.weak_click
rows = [1] if (len(sys.argv) > 4 and sys.argv[4] == "drop") else [0, 1]
def push_weak(good, transients, mp):
    if mp <= 0 or good.n_success < R.CLICK_GUARD_MIN_GOOD or good.lo.shape[1] < 3:
        return None
    lo, hi, factor = R._range_factors(good, mp, R.TRANSIENT_MIN_FACTOR)
    v = np.asarray(transients, float)
    for c in rows:
        if v[c, 2] * factor[c, 2] < lo[c, 2]:
            return R.TransientReason(good.axes[2], R.CHANGES[c], "below", float(v[c, 2]),
                                     float(good.lo[c, 2]), float(good.hi[c, 2]), 1.0)
    return None
for allm in [float(v) for v in sys.argv[2].split(",")]:
  for mp in [float(v) for v in sys.argv[3].split(",")]:
    def wc(good, transients, margin=1.5, mp=mp, allm=allm):
        if margin == TRANSFER_CLICK_MARGIN:
            return orig(good, transients, margin=margin)
        return orig(good, transients, margin=allm) or push_weak(good, transients, mp)
    V.weak_click = wc
    tot = {}
    for c in sys.argv[1].split(","):
        for s in evaluate(C[c], protocols=("states", "loo", "modes"), methods=("mapcli",)):
            e, f = tot.get(s.protocol, (0, 0))
            tot[s.protocol] = (e + int(s.stats.confusion[1][0]), f + int(s.stats.confusion[0][1]))
    print(f"all {allm} push {mp}", " ".join(f"{p} {e:3d} {f:3d}" for p, (e, f) in tot.items()),
          "errors", sum(a + b for a, b in tot.values()), flush=True)

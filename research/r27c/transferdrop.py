"""demos protocol: the transfer click guard on the push axis's drop only vs rise and drop
(margin 0.5), with the station guard as shipped. Usage: python transferdrop.py CORPORA"""
import sys, pickle, numpy as np
import mapcli.verdict as V
import mapcli.reasons as R
from mapcli.outcome import TRANSFER_CLICK_MARGIN
from mapcli.evaluation import evaluate
C = pickle.load(open("/work/research/corp_all.pkl", "rb"))
orig = R.weak_click
for mode in ("both", "drop"):
    def wc(good, transients, margin=1.5, mode=mode):
        r = orig(good, transients, margin=margin)
        if margin == TRANSFER_CLICK_MARGIN and mode == "drop" and r is not None and r.change != "drop":
            t = np.array(transients, float); t[0] = np.inf
            return orig(good, t, margin=margin)
        return r
    V.weak_click = wc
    for c in sys.argv[1].split(","):
        for s in evaluate(C[c], protocols=("demos",), methods=("mapcli", "good_only")):
            print(mode, c.split("/")[-1], s.method, "esc", int(s.stats.confusion[1][0]), "fr", int(s.stats.confusion[0][1]), flush=True)

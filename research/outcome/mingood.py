import sys, pickle, numpy as np
import mapcli.reasons as R
from mapcli.evaluation import evaluate
C = pickle.load(open("corp_all.pkl", "rb"))
import os
for mg in [int(v) for v in sys.argv[2].split(",")]:
    R.CLICK_GUARD_MARGIN = float(os.environ.get("MARGIN", "1.5"))
    import mapcli.verdict as V
    def wc(good, transients, mg=mg, margin=None):
        return next((r for r in R.find_transient_reasons(good, transients, margin=margin or R.CLICK_GUARD_MARGIN, min_good=mg)
                     if r.direction == "below"), None)
    V.weak_click = wc
    line = []
    for c in sys.argv[1].split(","):
        scores = evaluate(C[c], protocols=("states", "loo", "modes"), methods=("mapcli",))
        for proto in ("states", "loo", "modes"):
            rows = [s for s in scores if s.protocol == proto]
            esc = sum(int(s.stats.confusion[1][0]) for s in rows); nf = sum(int(s.stats.confusion[1].sum()) for s in rows)
            fr = sum(int(s.stats.confusion[0][1]) for s in rows); ns = sum(int(s.stats.confusion[0].sum()) for s in rows)
            line.append(f"{c.split('/')[-1]}:{proto} {esc}/{nf},{fr}/{ns}")
    print("min_good", mg, " | ".join(line), flush=True)

"""good_only row: the shipped push-drop guard, or beside it every axis's rises and drops at
margin M (a good-only model has no classifier to read the other axes). Usage:
python goodonly_axes.py CORPORA M,M (0: shipped)"""
import sys, pickle, numpy as np
import mapcli.verdict as V
import mapcli.reasons as R
from mapcli.evaluation import evaluate
C = pickle.load(open("/work/research/corp_all.pkl", "rb"))
orig = V.Checks.check_clicks
for m in [float(v) for v in sys.argv[2].split(",")]:
    def cc(self, evidence, line, m=m):
        f = orig(self, evidence, line)
        if f is not None or m <= 0 or self.naive_bayes is not None or self.clicks is None \
                or evidence.clicks is None or self.clicks.lo.shape[1] == 1 or self.off_rate(evidence):
            return f
        r = next((r for r in R.find_transient_reasons(self.clicks, evidence.clicks, margin=m,
                                                       min_good=R.CLICK_GUARD_MIN_GOOD)
                  if r.direction == "below"), None)
        return None if r is None else V.Finding(V.CLICKS, V._below(line), r)
    V.Checks.check_clicks = cc
    tot = {}
    for c in sys.argv[1].split(","):
        for s in evaluate(C[c], protocols=("states", "loo", "modes", "demos"), methods=("good_only",)):
            e, f = tot.get(s.protocol, (0, 0))
            tot[s.protocol] = (e + int(s.stats.confusion[1][0]), f + int(s.stats.confusion[0][1]))
    print("every-axis", m, " ".join(f"{p} {e:3d} {f:3d}" for p, (e, f) in tot.items()), "errors", sum(a + b for a, b in tot.values()), flush=True)

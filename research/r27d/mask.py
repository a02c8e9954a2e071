# Notebook (issue 27, run at 1bc0cb6 from a scratch folder with /work/research/corp_all.pkl,
# the station rows of the corpora as evaluate caches them). Conclusion in docs/method.md.
"""Conformity with some evidence kinds masked (their sd made huge, so z ~ 0).
Usage: python mask.py CORPORA KIND[,KIND] ...  (KIND: duration path residual rise drop level)"""
import sys, pickle, dataclasses
import numpy as np
import mapcli.conformity as mc
from mapcli.evaluation import evaluate
C = pickle.load(open("/work/research/corp_all.pkl", "rb"))
orig = mc.fit_conformity
for spec in sys.argv[2:] or ["none"]:
    kinds = set(spec.split(","))
    def fit(good, names, rate=mc.CONFORMITY_RATE, kinds=kinds):
        c = orig(good, names, rate)
        if c is None:
            return c
        m = np.array([n.split(" ")[-1] in kinds for n in names])
        d = int((~m).sum())
        sd = np.where(m, 1e9, c.sd)
        good = np.asarray(good, float)
        n = len(good)
        held = np.array([np.max(np.abs((good[i] - np.delete(good, i, 0).mean(0)) / np.where(m, 1e9, np.maximum(np.delete(good, i, 0).std(0, ddof=1), mc.SD_FLOOR)))) for i in range(n)])
        return dataclasses.replace(c, sd=sd, held_out=held, limit=mc.conformity_limit(n, d, rate))
    mc.fit_conformity = fit
    import mapcli.verdict as mv, mapcli.outcome as mo
    mo.fit_conformity = fit
    tot = {}
    for c in sys.argv[1].split(","):
        for s in evaluate(C[c], protocols=("states", "loo", "modes"), methods=("mapcli",)):
            e, f, ne, nf = tot.get(s.protocol, (0, 0, 0, 0))
            tot[s.protocol] = (e + int(s.stats.confusion[1][0]), f + int(s.stats.confusion[0][1]),
                               ne + int(s.stats.confusion[1].sum()), nf + int(s.stats.confusion[0].sum()))
    print(spec, " | ".join(f"{p} {e}/{ne} {f}/{nf}" for p, (e, f, ne, nf) in tot.items()),
          "errors", sum(a + b for a, b, _, _ in tot.values()), flush=True)

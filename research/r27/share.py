"""Conformity evidence with each click as a share of the run's own peak on that axis
(rise - level, drop - level in the log evidence) instead of (or beside) the click relative
to the demo's. Tuning seeds, states/loo/modes. Usage: python share.py CORPORA MODE..."""
import sys, pickle, numpy as np
import mapcli.verdict as V
import mapcli.conformity as M
from mapcli.evaluation import evaluate
C = pickle.load(open("/work/research/corp_all.pkl", "rb"))
orig_fit, orig_check = M.fit_conformity, M.Conformity.check

def transform(x, n, mode):
    x = np.asarray(x, dtype=float)
    rise, drop, level = x[..., 2 + n:2 + 2 * n], x[..., 2 + 2 * n:2 + 3 * n], x[..., 2 + 3 * n:]
    if mode == "replace":
        return np.concatenate([x[..., :2 + n], rise - level, drop - level, level], axis=-1)
    if mode == "add":
        return np.concatenate([x, rise - level, drop - level], axis=-1)
    if mode == "replace-nolevel":
        return np.concatenate([x[..., :2 + n], rise - level, drop - level], axis=-1)
    return x

for mode in sys.argv[2].split(","):
    def fit(good, names, rate=M.CONFORMITY_RATE, mode=mode):
        n = (len(names) - 2) // 4
        names2 = list(names)
        t = transform(good, n, mode)
        names2 = [f"f{i} x" for i in range(t.shape[1])] if t.shape[1] != len(names) else names
        c = orig_fit(t, names2, rate)
        if c is None:
            return None
        object.__setattr__(c, "_n", n)
        return c
    def check(self, values, mode=mode):
        n = getattr(self, "_n", None)
        return orig_check(self, transform(values, n, mode) if n is not None else values)
    V_fit = fit
    import mapcli.verdict
    mapcli.verdict.fit_conformity = fit if False else fit
    M.fit_conformity = fit
    M.Conformity.check = check
    tot = {}
    for c in sys.argv[1].split(","):
        for s in evaluate(C[c], protocols=("states", "loo", "modes"), methods=("mapcli",)):
            e, f = tot.get(s.protocol, (0, 0))
            tot[s.protocol] = (e + int(s.stats.confusion[1][0]), f + int(s.stats.confusion[0][1]))
    print(mode, tot, "errors", sum(a + b for a, b in tot.values()), flush=True)

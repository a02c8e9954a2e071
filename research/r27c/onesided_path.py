"""Conformity: evidence that only counts when above the good runs (a path farther from the
demo's, a residual larger), the rest two-sided. Usage: python onesided_path.py CORPORA WHICH
WHICH: none | path | path,residual | residual"""
import sys, pickle, numpy as np
import mapcli.conformity as CF
from mapcli.evaluation import evaluate
C = pickle.load(open("/work/research/corp_all.pkl", "rb"))
which = [] if sys.argv[2] == "none" else sys.argv[2].split(",")
orig = CF.Conformity.z
def z(self, values):
    out = orig(self, values)
    mask = np.array([any(n == w or n.endswith(" " + w) for w in which) for n in self.names])
    return np.where(mask, np.maximum(out, 0.0), out)
CF.Conformity.z = z
tot = {}
for c in sys.argv[1].split(","):
    for s in evaluate(C[c], protocols=tuple(sys.argv[3].split(",")) if len(sys.argv) > 3 else ("states", "loo", "modes"), methods=("mapcli",)):
        e, f = tot.get(s.protocol, (0, 0))
        tot[s.protocol] = (e + int(s.stats.confusion[1][0]), f + int(s.stats.confusion[0][1]))
print(sys.argv[2], " ".join(f"{p} {e:3d} {f:3d}" for p, (e, f) in tot.items()), "errors", sum(a + b for a, b in tot.values()), flush=True)

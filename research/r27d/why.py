# Notebook (issue 27, run at 1bc0cb6 from a scratch folder with /work/research/corp_all.pkl,
# the station rows of the corpora as evaluate caches them). Conclusion in docs/method.md.
"""Every conformity failure in the given protocol: all features beyond the limit."""
import sys, pickle
import numpy as np
import mapcli.conformity as mc
from mapcli.evaluation import evaluate
C = pickle.load(open("/work/research/corp_all.pkl", "rb"))
orig = mc.Conformity.check
def check(self, values):
    r = orig(self, values)
    if r is not None:
        z = self.z(values)
        over = [(self.names[k], round(float(z[k]), 1)) for k in np.argsort(-np.abs(z)) if abs(z[k]) > self.limit]
        print(f"  n={self.n_runs} limit={self.limit:.2f}", over)
    return r
mc.Conformity.check = check
for s in evaluate(C[sys.argv[1]], protocols=(sys.argv[2],), methods=("mapcli",)):
    print(s.protocol, s.stats.confusion.tolist())

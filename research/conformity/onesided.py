"""Clicks judged on the weak side: each rise/drop feature's tail split `share` below,
1 - share above (0.5: the shipped two-sided limit). Tuning seeds, states/loo/modes."""
import sys, os, pickle, math, numpy as np
import mapcli.conformity as M
from mapcli.numbers import t_quantile_two_sided as tq
from mapcli.evaluation import evaluate
C = pickle.load(open("corp_all.pkl", "rb"))
orig = M.Conformity.check
def make(share):
    def check(self, values):
        n, d = self.n_runs, len(self.names)
        z = self.z(values)
        click = np.array([nm.endswith(("rise", "drop")) for nm in self.names])
        f = math.sqrt(1 + 1 / n)
        lo = f * tq(n - 1, 2 * share * self.rate / d) if share > 0 else np.inf
        hi = f * tq(n - 1, 2 * (1 - share) * self.rate / d) if share < 1 else np.inf
        sev = np.where(click, np.where(z < 0, -z / lo, z / hi), np.abs(z) / self.limit)
        k = int(np.argmax(sev))
        if not sev[k] > 1.0:
            return None
        return M.Unconforming(self.names[k], float(z[k]), float(abs(z[k])), self.limit,
                              float(np.asarray(values)[k]), float(self.low[k]),
                              float(self.high[k]), 0.0)
    return check
for share in [float(v) for v in sys.argv[2].split(",")]:
    M.Conformity.check = make(share)
    line = []; tot = {}
    for c in sys.argv[1].split(","):
        scores = evaluate(C[c], protocols=("states", "loo", "modes"), methods=("mapcli",))
        for proto in ("states", "loo", "modes"):
            rows = [s for s in scores if s.protocol == proto]
            esc = sum(int(s.stats.confusion[1][0]) for s in rows)
            fr = sum(int(s.stats.confusion[0][1]) for s in rows)
            e, f = tot.get(proto, (0, 0)); tot[proto] = (e + esc, f + fr)
            line.append(f"{c.split('/')[-1]}:{proto} {esc},{fr}")
    print("share", share, " | ".join(line), "|| total", tot, flush=True)

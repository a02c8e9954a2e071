import sys, numpy as np
from free import C, free_feats
from tconf import nb_x
from mapcli.validation import nb_predict
from mapcli.labels import SUCCESS
for margin in (1.5, 2.0, 2.5, 3.0):
  for feat in ("nclick", "pclick"):
    fr = esc = 0
    for c in sys.argv[1].split(","):
        by = {}
        for d in C[c]: by.setdefault(d.dataset.task, []).append(d)
        for g in by.values():
            X = [nb_x(d) for d in g]
            K = [free_feats(d, [feat]) for d in g]
            for i, d in enumerate(g):
                y = np.array(d.labels) == SUCCESS
                lo, hi = K[i][y].min(0), K[i][y].max(0)
                edge = np.minimum(lo - margin * (hi - lo), lo + np.log(0.9))
                for j, o in enumerate(g):
                    if i == j: continue
                    v = nb_predict(X[i], list(d.labels), X[j]) >= 0.5
                    v &= ~np.any(K[j] < edge, axis=1)
                    yo = np.array(o.labels) == SUCCESS
                    fr += np.sum(yo & ~v); esc += np.sum(~yo & v)
    print(margin, feat, "FR", fr, "esc", esc, "err", fr + esc)

import sys, numpy as np
from free import C, free_feats
from mapcli.validation import nb_predict
from mapcli.labels import SUCCESS
COLS = {"fx":0,"fy":1,"fz":2,"tx":3,"ty":4,"tz":5}
def nb_x(d):
    n = len(d.axes); return d.outcome[:, :1 + n]
def sel(d, which):
    n = len(d.axes); ax = list(d.axes)
    y = np.array(d.labels) == SUCCESS
    peak = d.outcome[y][:, 1 + n:].mean(0)
    forces = [k for k, a in enumerate(ax) if a.startswith("f")]
    torques = [k for k, a in enumerate(ax) if a.startswith("t")]
    if which == "all": return list(range(n))
    f = [max(forces, key=lambda k: peak[k])] if forces else []
    t = [max(torques, key=lambda k: peak[k])] if torques else []
    return f if which == "push" else f + t
for which in ("push",):
  for margin in tuple(float(m) for m in sys.argv[2].split(",")):
    res = []
    for c in sys.argv[1].split(","):
        fr = esc = 0
        by = {}
        for d in C[c]: by.setdefault(d.dataset.task, []).append(d)
        for g in by.values():
            X = [nb_x(d) for d in g]
            K = [free_feats(d, ["pclick"]) for d in g]
            for i, d in enumerate(g):
                n = len(d.axes)
                y = np.array(d.labels) == SUCCESS
                cols = sel(d, which); cols = cols + [n + k for k in cols]
                lo, hi = K[i][y][:, cols].min(0), K[i][y][:, cols].max(0)
                edge = np.minimum(lo - margin * (hi - lo), lo + np.log(0.9))
                for j, o in enumerate(g):
                    if i == j: continue
                    v = nb_predict(X[i], list(d.labels), X[j]) >= 0.5
                    v &= ~np.any(K[j][:, cols] < edge, axis=1)
                    yo = np.array(o.labels) == SUCCESS
                    fr += np.sum(yo & ~v); esc += np.sum(~yo & v)
        res.append(f"{c.split('/')[-1]} FR {fr} esc {esc}")
    print(which, margin, " | ".join(res))

import sys, pickle, numpy as np
from mapcli.validation import nb_predict
from mapcli.labels import SUCCESS
C = pickle.load(open("corp.pkl", "rb")); C.update(pickle.load(open("hiro.pkl", "rb")))
COLS = {"fx":0,"fy":1,"fz":2,"tx":3,"ty":4,"tz":5}
def x_of(d, mode, share=0.08):
    ax = [COLS[a] for a in d.axes]
    w, p = d.raw[:, :6][:, ax], d.raw[:, 6:]
    dist = np.linalg.norm(p, axis=1)  # (n, steps)
    n, steps = dist.shape
    tail = int(np.ceil(share * steps))
    rows = []
    for i in range(n):
        if mode == "end":
            k = steps - 1
        else:
            k = int(np.flatnonzero(dist[i] <= dist[i].min() + 0.5e-3)[-1])  # last step near the closest approach
        lo = max(0, k + 1 - tail)
        rows.append([np.log(dist[i, k] + 1e-4), *w[i, :, lo:k + 1].mean(axis=1)])
    return np.array(rows)
for mode in ("end", "closest"):
    for c in sys.argv[1].split(","):
        fr = esc = ns = nf = 0
        by = {}
        for d in C[c]: by.setdefault(d.dataset.task, []).append(d)
        for g in by.values():
            X = [x_of(d, mode) for d in g]
            for i, d in enumerate(g):
                for j, o in enumerate(g):
                    if i == j: continue
                    v = nb_predict(X[i], list(d.labels), X[j]) >= 0.5
                    yo = np.array(o.labels) == SUCCESS
                    fr += np.sum(yo & ~v); esc += np.sum(~yo & v); ns += yo.sum(); nf += (~yo).sum()
        print(mode, c.split("/")[-1], f"FR {fr}/{ns} esc {esc}/{nf} acc {1-(fr+esc)/(ns+nf):.3f}")

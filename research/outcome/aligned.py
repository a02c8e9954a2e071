import sys, numpy as np
from free import C
from mapcli.validation import nb_predict
from mapcli.labels import SUCCESS
COLS = {"fx":0,"fy":1,"fz":2,"tx":3,"ty":4,"tz":5}
def x_of(d, share):
    ax = [COLS[a] for a in d.axes]
    N = d.wrenches.shape[1]; k = max(1, int(np.ceil(share * N)))
    final = d.wrenches[:, -k:, :][:, :, ax].mean(axis=1)
    end = np.log(np.linalg.norm(d.raw[:, 6:, -1], axis=1) + 1e-4)
    return np.column_stack([end, final])
for share in (0.04, 0.08, 0.15):
    fr = esc = ns = nf = 0
    for c in sys.argv[1].split(","):
        by = {}
        for d in C[c]: by.setdefault(d.dataset.task, []).append(d)
        for g in by.values():
            X = [x_of(d, share) for d in g]
            for i, d in enumerate(g):
                for j, o in enumerate(g):
                    if i == j: continue
                    v = nb_predict(X[i], list(d.labels), X[j]) >= 0.5
                    yo = np.array(o.labels) == SUCCESS
                    fr += np.sum(yo & ~v); esc += np.sum(~yo & v); ns += yo.sum(); nf += (~yo).sum()
    print(share, f"FR {fr}/{ns} esc {esc}/{nf} acc {1-(fr+esc)/(ns+nf):.3f}")

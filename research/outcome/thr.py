import sys, numpy as np
from free import C
from tconf import nb_x
from mapcli.validation import nb_predict
from mapcli.labels import SUCCESS
for thr in (0.5, 0.9, 0.99, 0.999):
    fr = esc = 0
    for c in sys.argv[1].split(","):
        by = {}
        for d in C[c]: by.setdefault(d.dataset.task, []).append(d)
        for g in by.values():
            X = [nb_x(d) for d in g]
            for i, d in enumerate(g):
                for j, o in enumerate(g):
                    if i == j: continue
                    v = nb_predict(X[i], list(d.labels), X[j]) >= thr
                    yo = np.array(o.labels) == SUCCESS
                    fr += np.sum(yo & ~v); esc += np.sum(~yo & v)
    print(thr, "FR", fr, "esc", esc)

import sys, numpy as np, collections
from free import C, free_feats
from tconf import nb_x
from mapcli.validation import nb_predict
from mapcli.labels import SUCCESS
feat = sys.argv[2] if len(sys.argv) > 2 else None
for corpus in sys.argv[1].split(","):
    by = {}
    for d in C[corpus]: by.setdefault(d.dataset.task, []).append(d)
    esc = collections.Counter(); tot = collections.Counter()
    for g in by.values():
        X = [nb_x(d) if feat is None else free_feats(d, feat.split("+")) for d in g]
        for i, d in enumerate(g):
            for j, o in enumerate(g):
                if i == j: continue
                v = nb_predict(X[i], list(d.labels), X[j]) >= 0.5
                for k, (lab, m) in enumerate(zip(o.labels, o.dataset.modes)):
                    if lab != SUCCESS:
                        tot[m] += 1; esc[m] += v[k]
    print(corpus.split("/")[-1], " ".join(f"{m}:{esc[m]}/{tot[m]}" for m in sorted(tot)))

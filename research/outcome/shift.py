import pickle, sys, numpy as np
from free import C, free_feats
from mapcli.labels import SUCCESS
for corpus in sys.argv[1].split(","):
  by = {}
  for d in C[corpus]: by.setdefault(d.dataset.task, []).append(d)
  for task, g in by.items():
    if len(g) < 2: continue
    groups = sys.argv[2].split(",")
    names = []
    for gname in groups:
        n = free_feats(g[0], [gname]).shape[1]
        names += [f"{gname}{k}" for k in range(n)]
    X = [np.hstack([free_feats(d, [gn]) for gn in groups]) for d in g]
    S = [x[np.array(d.labels) == SUCCESS] for x, d in zip(X, g)]
    F = [x[np.array(d.labels) != SUCCESS] for x, d in zip(X, g)]
    sh = []
    for i in range(len(g)):
        for j in range(len(g)):
            if i != j:
                sh.append(np.abs(S[j].mean(0) - S[i].mean(0)) / S[i].std(0, ddof=1))
    sh = np.median(sh, axis=0)
    # separation within: |mean fail - mean succ| / sd succ
    sep = np.median([np.abs(F[i].mean(0) - S[i].mean(0)) / S[i].std(0, ddof=1) for i in range(len(g))], axis=0)
    print(corpus.split('/')[-1], task, " ".join(f"{n}:{a:.1f}/{b:.1f}" for n, a, b in zip(names, sh, sep)))

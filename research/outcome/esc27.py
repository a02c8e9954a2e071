import sys, pickle, numpy as np
from mapcli.evaluation import mode_splits
from mapcli.conformity import fit_conformity, evidence_names
from mapcli.labels import SUCCESS
C = pickle.load(open("corp.pkl", "rb"))
for c in sys.argv[1].split(","):
    for d in C[c]:
        y = np.array(d.labels)
        for train, test, mode in mode_splits(d.dataset):
            if mode not in ("edge_latch", "partial_snap"): continue
            good = d.evidence[train][y[train] == SUCCESS]
            conf = fit_conformity(good, evidence_names(d.axes), 0.02)
            for i in test:
                if y[i] == SUCCESS: continue
                z = conf.z(d.evidence[i]); k = np.argsort(-np.abs(z))[:3]
                print(c.split('/')[-1], d.dataset.task[:6], d.dataset.name, mode, f"lim {conf.limit:.1f} n={conf.n_runs}", " ".join(f"{conf.names[j]}:{z[j]:+.1f}" for j in k))

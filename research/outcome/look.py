import sys, numpy as np
from free import C, free_feats
corpus, task = sys.argv[1], sys.argv[2]
for d in C[corpus]:
    if d.dataset.task != task: continue
    ax = list(d.axes)
    X = np.column_stack([free_feats(d, ["end"]), free_feats(d, ["final"]), free_feats(d, ["aclick"]), free_feats(d, ["peak"]), d.evidence[:, :2]])
    print(d.dataset.name, ax)
    order = np.argsort([m or "" for m in d.dataset.modes])
    for i in order:
        m = d.dataset.modes[i] or "ok"
        if m in ("ok", "edge_latch", "partial_snap"):
            print(f"  {m:13s}", " ".join(f"{v:7.2f}" for v in X[i]))

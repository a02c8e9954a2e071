"""NB across demos with variances inflated by a demo-shift term: var_c + k^2 var_success."""
import sys, numpy as np
from free import C, free_feats
from mapcli.labels import SUCCESS

def gnb(Xtr, ytr, Xte, k, floor=1e-6):
    s = ytr == SUCCESS
    ms, mf = Xtr[s].mean(0), Xtr[~s].mean(0)
    vs, vf = Xtr[s].var(0, ddof=1), Xtr[~s].var(0, ddof=1)
    v_pool = ((s.sum() - 1) * vs + ((~s).sum() - 1) * vf) / (len(ytr) - 2)
    vs = np.maximum(vs, 1e-3 * v_pool + floor); vf = np.maximum(vf, 1e-3 * v_pool + floor)
    add = k * k * vs
    vs2, vf2 = vs + add, vf + add
    ls = -0.5 * (np.log(vs2) + (Xte - ms) ** 2 / vs2).sum(1) + np.log(s.mean())
    lf = -0.5 * (np.log(vf2) + (Xte - mf) ** 2 / vf2).sum(1) + np.log(1 - s.mean())
    return 1 / (1 + np.exp(np.clip(lf - ls, -700, 700)))

def run(corpora, feats, k):
    fr = esc = ns = nf = st = stn = 0
    for corpus in corpora:
        by = {}
        for d in C[corpus]: by.setdefault(d.dataset.task, []).append(d)
        for g in by.values():
            X = [free_feats(d, feats) for d in g]
            for i, d in enumerate(g):
                y = np.array(d.labels)
                for j, o in enumerate(g):
                    if i == j: continue
                    v = gnb(X[i], y, X[j], k) >= 0.5
                    yo = np.array(o.labels) == SUCCESS
                    fr += np.sum(yo & ~v); esc += np.sum(~yo & v); ns += yo.sum(); nf += (~yo).sum()
    return fr, esc, ns, nf

if __name__ == "__main__":
    cs = sys.argv[1].split(",")
    for feats in sys.argv[2:]:
        for k in (0, 1, 2, 3, 5):
            fr, esc, ns, nf = run(cs, feats.split("+"), k)
            print(f"{feats:40s} k={k}: FR {fr}/{ns} esc {esc}/{nf} acc {1-(fr+esc)/(ns+nf):.3f}", flush=True)

"""Transfer evidence: NB + conformity across demos; extra conformity within (modes)."""
import sys, functools, numpy as np
from free import C
from mapcli.validation import nb_predict, cross_validate
from mapcli.verdict import station_predict, station_rows
from mapcli.evaluation import mode_splits
from mapcli.conformity import conformity_limit
from mapcli.labels import SUCCESS

COLS = {"fx":0,"fy":1,"fz":2,"tx":3,"ty":4,"tz":5}
TAIL = int(sys.argv[2]) if len(sys.argv) > 2 else 20

def parts(d):
    ax = [COLS[a] for a in d.axes]
    w, p = d.raw[:, :6][:, ax], d.raw[:, 6:]
    end = np.log(np.linalg.norm(p[:, :, -1], axis=1) + 1e-4)
    final = w[:, :, -TAIL:].mean(axis=2)
    return end, final, d.evidence[:, 0], d.evidence[:, 1]

def nb_x(d):
    end, final, rdur, path = parts(d)
    return np.column_stack([end, final])

def conf_x(d, scale):
    end, final, rdur, path = parts(d)
    import os
    if os.environ.get('NARROW'): return np.column_stack([end, rdur, path])
    return np.column_stack([end, final / scale, rdur, path])

def scale_of(d, idx):
    s = np.array(d.labels)[idx] == SUCCESS
    return np.abs(d.peaks[idx][s]).mean(axis=0)

def conform_fail(good, test, rate, floor=0.05):
    n, dd = good.shape
    lim = conformity_limit(n, dd, rate)
    z = (test - good.mean(0)) / np.maximum(good.std(0, ddof=1), floor)
    return np.abs(z).max(axis=1) > lim

def demos(corpus, rate, use_conf=True, prior=0.0):
    by = {}
    for d in C[corpus]: by.setdefault(d.dataset.task, []).append(d)
    fr = esc = n_s = n_f = 0
    for g in by.values():
        for i, d in enumerate(g):
            all_i = np.arange(len(d.labels))
            sc = scale_of(d, all_i)
            y = np.array(d.labels)
            for j, o in enumerate(g):
                if i == j: continue
                p = nb_predict(nb_x(d), list(d.labels), nb_x(o), prior_runs=prior)
                v = p >= 0.5
                if use_conf and rate > 0:
                    v &= ~conform_fail(conf_x(d, sc)[y == SUCCESS], conf_x(o, sc), rate)
                yo = np.array(o.labels) == SUCCESS
                fr += np.sum(yo & ~v); esc += np.sum(~yo & v); n_s += yo.sum(); n_f += (~yo).sum()
    return fr, esc, n_s, n_f

def modes(corpus, rate):
    esc = fr = n_s = n_f = 0
    esc0 = fr0 = 0
    for d in C[corpus]:
        X = station_rows(d.features, d.demo_transients, d.rates, d.evidence)
        y = np.array(d.labels)
        for train, test, mode in mode_splits(d.dataset):
            p = station_predict(X[train], list(y[train]), X[test])
            v0 = p >= 0.5
            sc = scale_of(d, train)
            cx = conf_x(d, sc)
            good = cx[train][y[train] == SUCCESS]
            v = v0 & ~conform_fail(good, cx[test], rate) if len(good) >= 5 else v0
            ys = y[test] == SUCCESS
            esc += np.sum(~ys & v); fr += np.sum(ys & ~v); esc0 += np.sum(~ys & v0); fr0 += np.sum(ys & ~v0)
            n_s += ys.sum(); n_f += (~ys).sum()
    return esc0, fr0, esc, fr, n_f, n_s

if __name__ == "__main__":
    cs = sys.argv[1].split(",")
    for rate in (0.0, 0.01, 0.02, 0.05):
        tot = np.zeros(4, int)
        for c in cs: tot += demos(c, rate)
        print(f"demos rate {rate}: FR {tot[0]}/{tot[2]} esc {tot[1]}/{tot[3]} acc {1-(tot[0]+tot[1])/(tot[2]+tot[3]):.3f}", flush=True)
    for rate in (0.01, 0.02):
        tot = np.zeros(6, int)
        for c in cs: tot += modes(c, rate)
        print(f"modes extra rate {rate}: shipped esc {tot[0]}/{tot[4]} fr {tot[1]}/{tot[5]} -> esc {tot[2]} fr {tot[3]}", flush=True)

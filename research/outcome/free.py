"""Demo-free features: do they transfer across demos (demos protocol)?"""
import pickle, sys, functools
import numpy as np
from mapcli.validation import nb_predict, cross_validate, ASSESS_THRESHOLD
from mapcli.verdict import station_predict, station_rows
from mapcli.labels import SUCCESS
from mapcli.runs import Run
from mapcli.ingest import ingest

C = pickle.load(open("corp_all.pkl", "rb"))
PRIOR = 2.0

def demo_duration(d):
    return d.dataset.demo_path

def free_feats(d, which):
    raw = d.raw  # (n, 9, 256)
    w, p = raw[:, :6], raw[:, 6:]
    cols = {"fx":0,"fy":1,"fz":2,"tx":3,"ty":4,"tz":5}
    ax = [cols[a] for a in d.axes]
    w = w[:, ax]
    dt = d.durations[:, None] / 255
    out = []
    if "dur" in which: out.append(np.log(d.durations)[:, None])
    if "end" in which: out.append(np.log(np.linalg.norm(p[:, :, -1], axis=1) + 1e-4)[:, None])
    if "endz" in which: out.append(p[:, 2, -8:].mean(axis=1)[:, None] * 1e3)
    if "peak" in which: out.append(np.log(np.abs(w).max(axis=2) + 1e-3))
    if "click" in which:
        k = 3
        dw = w[:, :, k:] - w[:, :, :-k]
        out.append(np.log(np.abs(dw).max(axis=2) + 1e-3))
    if "rise" in which:
        k = 3
        dw = np.abs(w[:, :, k:]) - np.abs(w[:, :, :-k])
        out.append(np.log(dw.max(axis=2) + 1e-3)); out.append(np.log(-dw.min(axis=2) + 1e-3))
    if "final" in which: out.append(w[:, :, -20:].mean(axis=2))
    if "mean" in which: out.append(np.abs(w).mean(axis=2))
    if "rdur" in which: out.append(d.evidence[:, :1])
    if "path" in which: out.append(d.evidence[:, 1:2])
    if "ev" in which: out.append(d.evidence)
    if "finz" in which: out.append(w[:, [list(d.axes).index("fz")] if "fz" in d.axes else [], -20:].mean(axis=2))
    if "aclick" in which:
        n = len(d.axes)
        from mapcli.features import TRANSIENT_FLOOR
        lr = np.log(np.maximum(d.demo_transients, TRANSIENT_FLOOR))
        out.append(d.evidence[:, 2 + n:2 + 2 * n] + lr[0]); out.append(d.evidence[:, 2 + 2 * n:2 + 3 * n] + lr[1])
    if "nclick" in which:
        n = len(d.axes)
        from mapcli.features import TRANSIENT_FLOOR
        lr = np.log(np.maximum(d.demo_transients, TRANSIENT_FLOOR))
        lp = np.log(np.maximum(d.peaks, 1e-6))
        out.append(d.evidence[:, 2 + n:2 + 2 * n] + lr[0] - lp); out.append(d.evidence[:, 2 + 2 * n:2 + 3 * n] + lr[1] - lp)
    if "pclick" in which:
        n = len(d.axes)
        from mapcli.features import TRANSIENT_FLOOR
        lr = np.log(np.maximum(d.demo_transients, TRANSIENT_FLOOR))
        lp = np.log(np.maximum(d.outcome[:, 1 + n:], 1e-6))
        out.append(d.evidence[:, 2 + n:2 + 2 * n] + lr[0] - lp); out.append(d.evidence[:, 2 + 2 * n:2 + 3 * n] + lr[1] - lp)
    if "rclick" in which:
        n = len(d.axes)
        out.append(d.evidence[:, 2 + n:2 + 3 * n])
    if "trans" in which: out.append(d.features["transient"])
    if "resid" in which: out.append(d.features["residual"])
    return np.hstack(out)

def nbp(prior):
    return functools.partial(nb_predict, prior_runs=prior)

def run(corpus, which, predict):
    ds = C[corpus]
    by = {}
    for d in ds: by.setdefault(d.dataset.task, []).append(d)
    dem_err = dem_n = dem_fr = dem_esc = 0
    st_err = st_n = 0
    for task, g in by.items():
        X = [free_feats(d, which) if which != "station" else
             station_rows(d.features, d.demo_transients, d.rates, d.evidence) for d in g]
        for i, d in enumerate(g):
            yv = np.array(d.labels)
            p = cross_validate(X[i], d.labels, 5, predict, stratified=True)
            st_err += np.sum((p >= 0.5) != (yv == SUCCESS)); st_n += len(yv)
            for j, o in enumerate(g):
                if j == i: continue
                p = predict(X[i], list(d.labels), X[j])
                y = np.array(o.labels) == SUCCESS
                v = p >= 0.5
                dem_err += np.sum(v != y); dem_n += len(y)
                dem_fr += np.sum(y & ~v); dem_esc += np.sum(~y & v)
    return dem_err, dem_n, dem_fr, dem_esc, st_err, st_n

if __name__ == '__main__':
  corpora = sys.argv[1].split(",")
  for which in sys.argv[2:]:
      parts = which.split("+") if which != "station" else "station"
      for prior in ([None] if which == "station" else [0.0, 2.0]):
          pred = station_predict if which == "station" else nbp(prior)
          tot = np.zeros(6, int)
          line = []
          for c in corpora:
              r = run(c, parts, pred); tot += r
              line.append(f"{c.split('/')[-1]}: demos {1-r[0]/r[1]:.3f} (fr {r[2]} esc {r[3]}) states {1-r[4]/r[5]:.3f}")
          print(f"{which:30s} prior={prior}  TOTAL demos err {tot[0]}/{tot[1]} fr {tot[2]} esc {tot[3]}  states err {tot[4]}/{tot[5]} | " + " | ".join(line), flush=True)
  
"""Candidate click measures on the push axis from the raw wrench stream: how far (in good-
run sd of the log) do edge_latch / partial_snap runs sit from the good runs, against the
shipped feature (mean of the 5 largest per-sample drops/rises)? Usage: python clickmeas.py ROOT..."""
import sys, csv, glob
import numpy as np
from numpy.lib.stride_tricks import sliding_window_view as sw
from mapcli.logs import read_log

def measures(w, rate):
    out = {}
    for ax in (2,):
        f = w[:, ax]
        sgn = np.sign(np.median(f[np.abs(f) > 0.5 * np.abs(f).max()]))  # the push direction
        f = f * sgn                                   # pressing force, positive
        d = np.diff(f)
        out["top5 drop"] = np.mean(np.sort(-d)[-5:])
        out["top5 rise"] = np.mean(np.sort(d)[-5:])
        out["top1 drop"] = np.max(-d)
        k = max(2, int(round(0.02 * rate)))          # 20 ms
        win = sw(f, k + 1)
        out["win20 drop"] = np.max(win[:, 0] - win.min(1))
        k = max(2, int(round(0.05 * rate)))
        win = sw(f, k + 1)
        out["win50 drop"] = np.max(win[:, 0] - win.min(1))
        out["peak"] = f.max()
        out["win20 drop/peak"] = out["win20 drop"] / out["peak"]
        out["top5 drop/peak"] = out["top5 drop"] / out["peak"]
        # the snap: largest drop in 20 ms from a point that is the max of the preceding 100 ms
        k2 = max(2, int(round(0.1 * rate)))
        pre = np.array([f[max(0, i - k2):i + 1].max() for i in range(len(f))])
        k = max(2, int(round(0.02 * rate)))
        fut = sw(np.concatenate([f, np.full(k, f[-1])]), k + 1).min(1)[:len(f)]
        snap = (f >= pre - 1e-12)
        out["snap drop"] = np.max(np.where(snap, f - fut, 0.0))
    return out

rows = []
for root in sys.argv[1:]:
    for ds in sorted(glob.glob(f"{root}/*snap_fit/dataset*")):
        truth = {r["log"]: (r["label"], r["failure_mode"]) for r in csv.DictReader(open(f"{ds}/truth.csv"))}
        for log, (label, mode) in truth.items():
            L = read_log(f"{ds}/{log}")
            t = L.wrench.t_ns; rate = 1e9 / np.median(np.diff(t))
            rows.append((root, ds, label, mode or "success", measures(L.wrench.values, rate)))
names = list(rows[0][4])
import collections
res = collections.defaultdict(list)
for ds in sorted({r[1] for r in rows}):
    here = [r for r in rows if r[1] == ds]
    good = [r for r in here if r[2] == "success"]
    for nm in names:
        g = np.log([r[4][nm] for r in good]); mu, sd = g.mean(), max(g.std(ddof=1), 0.05)
        for r in here:
            if r[2] == "success": continue
            res[(ds.split("/")[-2], r[3], nm)].append((np.log(r[4][nm]) - mu) / sd)
for task_mode in sorted({(k[0], k[1]) for k in res}):
    if task_mode[1] not in ("edge_latch", "partial_snap"): continue
    print(task_mode)
    for nm in names:
        z = np.array(res[(task_mode[0], task_mode[1], nm)])
        print(f"   {nm:16s} median z {np.median(z):+6.1f}  share |z|>4: {np.mean(np.abs(z) > 4):.2f}  share z<-4: {np.mean(z < -4):.2f}")

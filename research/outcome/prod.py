import sys, pickle, numpy as np
from mapcli.validation import nb_predict
from mapcli.labels import SUCCESS
from mapcli.outcome import fit_transfer
C = pickle.load(open(sys.argv[1], "rb"))
for c, ds in C.items():
    by = {}
    for d in ds: by.setdefault(d.dataset.task, []).append(d)
    tot = np.zeros(4, int)
    for g in by.values():
        for i, d in enumerate(g):
            n = len(d.axes)
            tr = fit_transfer(d.outcome[:, :1+n], d.outcome[:, 1+n:], d.evidence, list(d.labels), d.axes, 0.02)
            for j, o in enumerate(g):
                if i == j: continue
                v = nb_predict(d.outcome[:, :1+n], list(d.labels), o.outcome[:, :1+n]) >= 0.5
                ev = np.array([tr.evidence(a, b) for a, b in zip(o.outcome[:, :1+n], o.evidence)])
                s = tr.conformity.score(ev); bad = s > tr.conformity.limit
                yo = np.array(o.labels) == SUCCESS
                tot += [np.sum(yo & ~v), np.sum(~yo & v), np.sum(yo & bad), np.sum(~yo & bad)]
                if c.endswith("hiro_mcap"):
                    z = tr.conformity.z(ev[yo]); print(o.dataset.name, "worst features", [tr.conformity.names[k] for k in np.argmax(np.abs(z), axis=1)][:8], np.round(np.abs(z).max(1)[:8],1), "limit", round(tr.conformity.limit,1))
    print(c, "NB FR esc", tot[:2], "conformity fails good", tot[2], "fails bad", tot[3])

"""Where the modes/states verdict errors come from on the tuning seeds: per error, which
check failed a good run (and conformity's feature), or how near the limit a passed failure
was. Usage: python attrib.py PROTOCOL CORPUS..."""
import sys, pickle, collections, numpy as np
from mapcli.evaluation import mode_splits, _inputs
from mapcli.verdict import split_station_rows, fit_station_checks, _row_evidence
from mapcli.decision import station_feature_kinds
from mapcli.conformity import evidence_names
from mapcli.validation import stratified_folds
C = pickle.load(open("/work/research/corp_all.pkl", "rb"))
proto = sys.argv[1]
fr = collections.Counter(); esc = []; catch = collections.Counter(); nfr = nesc = 0
for c in sys.argv[2:]:
    for d in C[c]:
        x = _inputs(d, "mapcli"); y = list(d.labels); names = evidence_names(d.axes)
        if proto == "modes":
            splits = [(tr, te, m) for tr, te, m in mode_splits(d.dataset)]
        else:
            fo = stratified_folds(y, 5)
            splits = [(np.setdiff1d(np.arange(len(y)), f), f, None) for f in fo]
        kinds = station_feature_kinds()
        for tr, te, mode in splits:
            train = split_station_rows(x[tr], kinds); test = split_station_rows(x[te], kinds)
            kind, checks = fit_station_checks(train, [y[i] for i in tr])
            demos = {row.tobytes() for row in train.demo}
            for j, i in enumerate(te):
                ev = _row_evidence(test, j, kind, demos)
                J = checks.judge(ev)
                good = y[i] == "success"
                conf = checks.conformity
                r = None
                if conf is not None and ev.conformity is not None:
                    z = conf.z(ev.conformity); k = int(np.argmax(np.abs(z)))
                    r = (names[k], float(z[k]), conf.limit, conf.n_runs)
                if good and not J.passed:
                    nfr += 1
                    why = [f.check for f in J.findings] or ["nb"]
                    if J.p_classifier is not None and J.p_classifier < 0.5: why = ["nb"] + why
                    key = "+".join(why)
                    if "conformity" in why: key += ":" + r[0].split(" ")[-1] + (" " + r[0].split(" ")[0] if " " in r[0] else "")
                    fr[key] += 1
                if not good:
                    if J.passed:
                        nesc += 1
                        esc.append((c.split("/")[-1], d.dataset.task[:8], d.dataset.name, mode,
                                    round(J.p_classifier, 3), r and (r[0], round(r[1], 1), round(r[2], 1), r[3])))
                    else:
                        why = [f.check for f in J.findings]
                        if J.p_classifier is not None and J.p_classifier < 0.5: why = ["nb"] + why
                        catch["+".join(why)] += 1
print("false rejects", nfr)
for k, v in fr.most_common(): print(f"  {v:3d} {k}")
print("caught by", dict(catch.most_common()))
print("escapes", nesc)
for e in esc: print("  ", e)

"""The classifier's variance prior (pseudo-runs) against the three within-dataset protocols
on the tuning seeds, with the shipped checks. Usage: python prior.py CORPORA NU,NU,..."""
import sys, pickle
import mapcli.classifier as K
from mapcli.evaluation import evaluate
C = pickle.load(open("/work/research/corp_all.pkl", "rb"))
for nu in [float(v) for v in sys.argv[2].split(",")]:
    K.VARIANCE_PRIOR_RUNS = nu
    tot = {}
    for c in sys.argv[1].split(","):
        for s in evaluate(C[c], protocols=("states", "loo", "modes"), methods=("mapcli",)):
            e, f = tot.get(s.protocol, (0, 0))
            tot[s.protocol] = (e + int(s.stats.confusion[1][0]), f + int(s.stats.confusion[0][1]))
    print("prior runs", nu, tot, "errors", sum(a + b for a, b in tot.values()), flush=True)

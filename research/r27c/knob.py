"""Set module attributes (MOD.NAME=VALUE ...) and print states/loo/modes escapes and false
rejects of the mapcli row on the given corpora. Usage: python knob.py CORPORA [MOD.ATTR=V ...]"""
import sys, pickle, importlib
from mapcli.evaluation import evaluate
C = pickle.load(open("/work/research/corp_all.pkl", "rb"))
for kv in sys.argv[2:]:
    k, v = kv.split("=")
    mod, attr = k.rsplit(".", 1)
    setattr(importlib.import_module(mod), attr, eval(v))
tot = {}
for c in sys.argv[1].split(","):
    for s in evaluate(C[c], protocols=("states", "loo", "modes"), methods=("mapcli",)):
        e, f, ne, nf = tot.get(s.protocol, (0, 0, 0, 0))
        tot[s.protocol] = (e + int(s.stats.confusion[1][0]), f + int(s.stats.confusion[0][1]),
                           ne + int(s.stats.confusion[1].sum()), nf + int(s.stats.confusion[0].sum()))
print(" ".join(sys.argv[2:]) or "shipped", " | ".join(f"{p} {e}/{ne} {f}/{nf}" for p, (e, f, ne, nf) in tot.items()),
      "errors", sum(a + b for a, b, _, _ in tot.values()), flush=True)

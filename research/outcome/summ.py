import json, sys, collections
for f in sys.argv[1:]:
    for line in open(f):
        r = json.loads(line)
        if r["record"] == "summary" and r["method"] in ("mapcli", "good_only", "residual"):
            p = r["pooled"]
            c = p["confusion"]
            print(f.split("/")[-1], r["protocol"], r["method"], f"acc {p['accuracy']:.3f}", "esc", c[1][0], "/", c[1][0]+c[1][1], "FR", c[0][1], "/", c[0][0]+c[0][1])

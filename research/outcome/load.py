"""Load featurized corpora (cached) into a pickle for research."""
import sys, pickle, glob
from pathlib import Path
from mapcli.corpus import load_dataset, featurize

def dirs(root):
    return sorted(Path(p).parent for p in glob.glob(f"{root}/*/*/labels.csv"))

out = {}
for root in sys.argv[2:]:
    ds = []
    for d in dirs(root):
        ds.append(featurize(load_dataset(d), cache=Path("/work/cache"), jobs=2))
        print(root, d, flush=True)
    out[root] = ds
pickle.dump(out, open(sys.argv[1], "wb"))

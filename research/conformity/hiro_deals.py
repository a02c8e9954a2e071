"""HIRO states under shuffled fold deals: copies of each dataset with labels.csv rows in
a seeded random order (logs symlinked), so the round-robin deal of evaluate's stratified
folds is a random stratified split. Usage: python perm.py HIRO_ROOT OUT SEED..."""
import csv, os, random, sys
from pathlib import Path
root, out = Path(sys.argv[1]), Path(sys.argv[2])
for seed in map(int, sys.argv[3:]):
    for ds in sorted(root.glob("*/dataset*")):
        dst = out / f"perm{seed}" / ds.parent.name / ds.name
        dst.mkdir(parents=True, exist_ok=True)
        for f in ds.iterdir():
            if f.name != "labels.csv" and not (dst / f.name).exists():
                os.symlink(f.resolve(), dst / f.name)
        rows = list(csv.reader(open(ds / "labels.csv")))
        head, body = rows[0], rows[1:]
        random.Random(seed).shuffle(body)
        with open(dst / "labels.csv", "w", newline="") as fh:
            csv.writer(fh).writerows([head] + body)

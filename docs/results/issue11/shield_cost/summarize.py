"""Mean +- Student-t 95% half-width over the checkpoints whose path contains PATTERN, per horizon."""
import json, sys
from scipy import stats
import numpy as np
pattern, paths = sys.argv[1], sys.argv[2:]
rows = {}
for path in paths:
    for r in json.load(open(path))["results"]:
        if pattern in r["checkpoint"]:
            for h, rec in r["horizons"].items():
                rows.setdefault(h, []).append((r["checkpoint"], rec))
def ci(v):
    v = np.asarray([x for x in v if x is not None], float)
    if len(v) < 2: return f"{v.mean():.3f}"
    return f"{v.mean():.3f} ± {stats.t.ppf(0.975, len(v)-1) * v.std(ddof=1) / np.sqrt(len(v)):.3f}"
for h, recs in rows.items():
    print(f"{pattern} shield {h}: n={len(recs)}", "cf", ci([r["success_rate"] for _, r in recs]),
          "(" + " / ".join(f"{r['success_rate']:.2f}" for _, r in sorted(recs)) + ")",
          "path", ci([r["path_ratio"] for _, r in recs]), "turns", ci([r["turns"] for _, r in recs]),
          "steered", ci([r.get("shield_interventions", 0.0) for _, r in recs]))

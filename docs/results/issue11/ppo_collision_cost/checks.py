"""Per seed: the greedy checks of a PPO run (usv-train log), under collision -2 and -5.

The paths are where the runs of this folder's README wrote their logs and run folders:
change them to yours. Writes the JSON to the path given as the one argument.
"""
import re, sys, json, statistics as st
from pathlib import Path
from scipy import stats
pat = re.compile(r"greedy check at (\d+) frames: success ([\d.]+) \(reached ([\d.]+)\)")
out = {}
for c in ("2", "5"):
    rows = []
    for s in range(5):
        text = Path(f"/work/runs/ppo_checks/c{c}_s{s}.log").read_text(errors="replace")
        checks = [(int(f), float(a), float(b)) for f, a, b in pat.findall(text)]
        arrivals = sum(b for *_, b in checks)
        touched_of_arrivals = sum(b - a for _, a, b in checks) / arrivals if arrivals else None
        eval_ = json.loads(Path(f"/work/runs/ppo_checks/c{c}_s{s}/eval.json").read_text())
        rec = eval_[next(iter(eval_))]
        rows.append(dict(seed=s, checks=len(checks), touched_of_arrivals=touched_of_arrivals,
                         final_success=rec["success_rate"], final_reach=rec["reach_rate"],
                         final_collisions=rec["collisions"], path_ratio=rec.get("path_ratio"), turns=rec.get("turns")))
    out[c] = rows
def ci(v):
    v=[x for x in v if x is not None]; m=st.mean(v)
    return m, (stats.t.ppf(0.975,len(v)-1)*st.stdev(v)/len(v)**0.5 if len(v)>1 else None)
for c, rows in out.items():
    print(f"collision -{c}")
    for r in rows: print("  ", r)
    for k in ("touched_of_arrivals","final_success","final_reach","path_ratio","turns"):
        m,h=ci([r[k] for r in rows]); print(f"   {k}: {m:.3f} ± {h:.3f}")
json.dump(out, open(sys.argv[1], "w"), indent=1) if len(sys.argv)>1 else None

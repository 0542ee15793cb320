"""Validation success at every greedy check, per run, from the `*_checks.txt` files beside this
script (the `greedy check at N frames: success S ...` lines each run printed); writes
validation_checks.png and prints each run's mean over the checks from 100k frames on."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path(__file__).resolve().parent
LINE = re.compile(r"greedy check at (\d+) frames: success ([0-9.]+)")
FROM_FRAMES = 100_000


def main() -> None:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for path in sorted(HERE.glob("*_checks.txt")):
        points = [(int(f), float(s)) for f, s in LINE.findall(path.read_text())]
        late = [s for f, s in points if f >= FROM_FRAMES]
        name = path.name.removesuffix("_checks.txt")
        print(
            f"{name}: mean {sum(late) / len(late):.3f} over {len(late)} checks from {FROM_FRAMES}"
        )
        style = "-" if name.startswith(("default", "combined")) else "--"
        width = 2.0 if name.startswith("combined") else 1.0
        ax.plot([f for f, _ in points], [s for _, s in points], style, label=name, lw=width)
    ax.set_xlabel("training frames")
    ax.set_ylabel("collision-free success, 50 validation maps")
    ax.set_ylim(0.5, 1.01)
    ax.axhline(0.98, color="grey", lw=0.8, ls=":")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("Greedy checks on unseen maps (+experiment=cluttered_generalisation)")
    fig.tight_layout()
    fig.savefig(HERE / "validation_checks.png", dpi=120)
    sys.stdout.flush()


if __name__ == "__main__":
    main()

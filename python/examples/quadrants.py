"""The four quadrant runs round the same central disc, overlaid: the avoidance behaves the
same in every direction (no quadrant-dependent sign errors in the heading error).

Usage: python quadrants.py [OUT_DIR]   (default ./out); writes OUT_DIR/quadrants.png.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import vff  # noqa: E402


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
    out.mkdir(parents=True, exist_ok=True)
    names = [f"quadrant-{q}" for q in ("ne", "nw", "sw", "se")]
    results = vff.run_many([vff.Scenario.builtin(n) for n in names])
    fig, ax = plt.subplots(figsize=(7, 6.5), layout="constrained")
    vff.plot.compare(results, names, ax=ax)
    ax.set_title("four quadrants, one central obstacle (rotating sonar)")
    path = out / "quadrants.png"
    fig.savefig(path, dpi=120)
    for name, res in zip(names, results):
        ratio = res.metrics["path_ratio"]
        print(f"{name}: {res.outcome} at {res.outcome_time:.1f} s, path ratio {ratio:.2f}")
    print(path)


if __name__ == "__main__":
    main()

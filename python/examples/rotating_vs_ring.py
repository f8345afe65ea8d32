"""One turret sonar against a ring of 12, in the same world (a box across the direct line).

Usage: python rotating_vs_ring.py [OUT_DIR]   (default ./out); writes
OUT_DIR/rotating_vs_ring.png.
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
    names = ["ring12", "rotating"]
    results = vff.run_many([vff.Scenario.builtin(n) for n in names])
    fig, axes = plt.subplots(1, 2, figsize=(13, 5), layout="constrained")
    for ax, name, res in zip(axes, names, results):
        vff.plot.trajectory(res, ax=ax)
        rate = res.metrics["readings_per_second"]
        ax.set_title(f"{name}: {res.outcome} at {res.outcome_time:.1f} s, {rate:.1f} readings/s")
    path = out / "rotating_vs_ring.png"
    fig.savefig(path, dpi=120)
    for name, res in zip(names, results):
        print(f"{name}: {res.outcome}, {res.metrics['readings_per_second']:.1f} readings/s")
    print(path)


if __name__ == "__main__":
    main()

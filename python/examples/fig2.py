"""The paper's figure 2: the obstacle cluster with k1 = 10, k2 = 7 (2a) and k1 = 7, k2 = 5
(2b), side by side. The smaller gains zigzag less.

Usage: python fig2.py [OUT_DIR]   (default ./out); writes OUT_DIR/fig2.png.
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
    names = ["paper-fig2a", "paper-fig2b"]
    results = vff.run_many([vff.Scenario.builtin(n) for n in names])
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5), layout="constrained")
    for ax, name, res in zip(axes, names, results):
        vff.plot.trajectory(res, ax=ax)
        ax.set_title(
            f"{name}: zigzag {res.metrics['zigzag_index']:.2f} /m, {res.outcome_time:.1f} s"
        )
    path = out / "fig2.png"
    fig.savefig(path, dpi=120)
    for name, res in zip(names, results):
        print(f"{name}: {res.outcome}, zigzag index {res.metrics['zigzag_index']:.2f} /m")
    print(path)


if __name__ == "__main__":
    main()

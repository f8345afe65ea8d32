"""A k1 x k2 sweep on paper-fig2b: heat map of the zigzag index (turn-rate sign reversals
per metre). Cells in which the robot did not reach the target are hatched.

Usage: python sweep_k1_k2.py [OUT_DIR]   (default ./out); writes OUT_DIR/sweep_k1_k2.png
and OUT_DIR/sweep_k1_k2.csv (one row per run).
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
    base = vff.Scenario.builtin("paper-fig2b")
    grid = {
        "controller.k1": [0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 4.0, 7.0, 10.0],
        "controller.k2": [1.0, 2.0, 3.0, 5.0, 7.0, 10.0],
    }
    df = vff.sweep(base, grid)
    df.to_csv(out / "sweep_k1_k2.csv", index=False)
    fig, ax = plt.subplots(figsize=(8, 5.5), layout="constrained")
    vff.plot.sweep_map(df, "controller.k1", "controller.k2", "zigzag_index", ax=ax)
    ax.set_title("paper-fig2b: zigzag index (1/m); hatched: not reached")
    path = out / "sweep_k1_k2.png"
    fig.savefig(path, dpi=120)
    reached = df[df["outcome"] == "reached"]
    best = reached.sort_values("zigzag_index", kind="stable").iloc[0]
    print(
        f"{len(df)} runs, {len(reached)} reached; smoothest: k1 = {best['controller.k1']:g}, "
        f"k2 = {best['controller.k2']:g} (zigzag {best['zigzag_index']:.2f} /m)"
    )
    print(path)


if __name__ == "__main__":
    main()

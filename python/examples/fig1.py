"""The paper's figure 1: a straight run to a target 3 m ahead in free space.

Usage: python fig1.py [OUT_DIR]   (default ./out); writes OUT_DIR/fig1.png.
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
    res = vff.run(vff.Scenario.builtin("paper-fig1"))
    fig, ax = plt.subplots(figsize=(7, 5), layout="constrained")
    vff.plot.trajectory(res, ax=ax)
    path = out / "fig1.png"
    fig.savefig(path, dpi=120)
    ratio = res.metrics["path_ratio"]
    print(f"{res.outcome} at {res.outcome_time:.2f} s, path ratio {ratio:.2f}: {path}")


if __name__ == "__main__":
    main()

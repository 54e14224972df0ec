"""The figure of docs/third_order.md: cubic and quintic splines (paths/csv_path.py) through a few
rows of one joint that rise in a step, and their third derivative.  Run from the repository root:
python docs/figures/quintic_overshoot.py (writes docs/figures/quintic_overshoot.png and prints the
overshoot figures the page quotes)."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from paths.csv_path import SplinePath  # noqa: E402

ROWS = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])  # a step, given by six rows
S = np.linspace(0.0, 1.0, len(ROWS))  # the rows' parameter (an s column)


def overshoot(interp: str) -> dict:
    path = SplinePath("step", ROWS[:, None], s=S, space="joint", interp=interp)
    x = np.linspace(0, 1, 20001)
    q = path(x)[:, 0]
    return {"path": path, "x": x, "q": q, "above": float(q.max() - 1), "below": float(-q.min()),
            "q3": float(np.abs(path.third(x)).max())}


OUT = Path(__file__).with_suffix(".png")


def main(out: Path = OUT) -> dict:
    res = {k: overshoot(k) for k in ("cubic", "quintic")}
    fig, (ax, ax3) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for k, r in res.items():
        ax.plot(r["x"], r["q"], label=f"{k}: overshoot {r['above']:.3f} above, {r['below']:.3f} below")
        ax3.plot(r["x"], r["path"].third(r["x"])[:, 0], label=k)
    ax.plot(S, ROWS, "ko", label="rows")
    ax.set_ylabel("q (rad)")
    ax.legend(fontsize=8)
    ax3.set_ylabel("q''' (rad)")
    ax3.set_xlabel("s")
    ax3.legend(fontsize=8)
    fig.suptitle("A step given by six rows: the quintic overshoots more, its q''' is continuous")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    return {k: {m: r[m] for m in ("above", "below", "q3")} for k, r in res.items()}


if __name__ == "__main__":
    print(main())

"""The Heinrich (1992) submarine landslide from Python: run it coarsely, plot its three
gauges, then recover the block's friction from a synthetic gauge record with SciPy.

    pip install "./python[examples]"
    python python/examples/submarine_friction.py [--out runs/python_example]

About a minute on 2 cores: one run at dx = 0.036 m to 3 s (the README's first command), then
at dx = 0.05 m to 1.5 s a "measurement" at μ = 0.10 and a Nelder–Mead search from μ = 0.163
that stops after at most 10 runs. Writes gauges.png and friction_fit.png into --out.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display needed

import matplotlib.pyplot as plt
import numpy as np
import slidewave
from scipy.optimize import minimize

REPO = Path(__file__).resolve().parents[2]
SCENE = REPO / "scenes" / "heinrich_submarine.ron"


def plot_gauges(run: slidewave.Run, path: Path) -> None:
    g = run.gauges
    fig, axes = plt.subplots(len(g.columns) - 1, 1, sharex=True, figsize=(7, 6))
    for ax, name in zip(axes, g.columns[1:]):
        ax.plot(g["t"], 100 * g[name], lw=1.2)
        ax.set_ylabel(f"{name}: η (cm)")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    s = run.summary
    axes[0].set_title(f"Heinrich submarine slide, dx = {s['dx']} m, {s['steps']} steps, {s['wall_time_s']:.0f} s wall")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("runs/python_example"))
    ap.add_argument("--max-evals", type=int, default=10, help="most simulations in the friction fit")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    # 1. The coarse submarine run, its three gauges as NumPy arrays, and a figure of them.
    scene = slidewave.load(SCENE, dx=0.036, end_time=3.0)
    print(scene, scene.check())
    # A tqdm bar on a terminal; a log (CI) gets no bar.
    run = scene.run(args.out / "coarse", progress=sys.stderr.isatty())
    print(run)
    for name in run.gauges.columns[1:]:
        eta = run.gauges[name]
        print(f"  {name}: max η = {100 * np.nanmax(eta):.2f} cm, min η = {100 * np.nanmin(eta):.2f} cm")
    plot_gauges(run, args.out / "gauges.png")
    print(f"wrote {args.out / 'gauges.png'}")

    # 2. A synthetic record: gauge g4m of a run at a known friction, on a coarser, shorter run.
    fit = {"dx": 0.05, "end_time": 1.5}
    mu_true = 0.10
    work = Path(tempfile.mkdtemp(prefix="slidewave_fit_", dir=args.out))
    target = slidewave.load(SCENE, {"block.friction": mu_true}, **fit).run(work / "target")
    t_obs, eta_obs = target.gauges["t"], target.gauges["g4m"]

    history: list[tuple[float, float]] = []
    seen: dict[float, float] = {}

    def rmse(x: np.ndarray) -> float:
        mu = float(np.clip(x[0], 0.0, 0.3))
        if mu in seen:  # Nelder–Mead may ask again for a point on the bound
            return seen[mu]
        r = slidewave.load(SCENE, {"block.friction": mu}, **fit).run(work / f"eval_{len(history):03d}")
        if r.status != "ok":
            return float("inf")
        err = slidewave.compare(t_obs, eta_obs, r.gauges["t"], r.gauges["g4m"])["rmse"]
        history.append((mu, err))
        seen[mu] = err
        print(f"  eval {len(history):2d}: μ = {mu:.4f}, RMSE(g4m) = {1000 * err:.3f} mm", flush=True)
        return err

    res = minimize(
        rmse,
        x0=[0.163],
        method="Nelder-Mead",
        bounds=[(0.0, 0.3)],
        options={"maxfev": args.max_evals, "xatol": 2e-3, "initial_simplex": [[0.163], [0.211]]},
    )
    mu_fit = float(res.x[0])
    print(f"friction fit: μ = {mu_fit:.4f} (target {mu_true}), RMSE {1000 * res.fun:.3f} mm, {res.nfev} runs: {res.message}")

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    mus, errs = np.array(history).T
    a.plot(mus, 1000 * errs, "o")
    a.axvline(mu_true, color="k", ls="--", label=f"target μ = {mu_true}")
    a.set_xlabel("block friction μ")
    a.set_ylabel("RMSE of g4m (mm)")
    a.legend()
    best = slidewave.open_run(work / f"eval_{int(np.argmin(errs)):03d}")
    b.plot(t_obs, 100 * eta_obs, "k", lw=2, label=f"target (μ = {mu_true})")
    b.plot(best.gauges["t"], 100 * best.gauges["g4m"], "C1--", label=f"fit (μ = {mu_fit:.3f})")
    b.set_xlabel("t (s)")
    b.set_ylabel("g4m: η (cm)")
    b.legend()
    fig.tight_layout()
    fig.savefig(args.out / "friction_fit.png", dpi=120)
    print(f"wrote {args.out / 'friction_fit.png'}")


if __name__ == "__main__":
    main()

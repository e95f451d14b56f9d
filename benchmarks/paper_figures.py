"""The paper's Figures 4, 5, 6, 8 and 9 redrawn from our runs (PNG, matplotlib's Agg backend)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from autopilot.model import ssa  # noqa: E402
from benchmarks.closed_loop import RunLog  # noqa: E402

STYLE = {"SMC": "tab:red", "DSMC": "tab:blue", "OSMC": "tab:green", "PID": "tab:orange",
         "SMC-water": "tab:purple"}
PAPER = ("SMC", "DSMC", "OSMC")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig4_track(logs: dict[str, RunLog], path: Path) -> Path:
    """3-D track and its three projections (paper Fig. 4)."""
    ref = next(iter(logs.values()))
    fig = plt.figure(figsize=(11, 8))
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    ax3.plot(ref["x_d"], ref["y_d"], ref["z_d"], "k--", lw=1, label="reference")
    planes = [("x", "y"), ("x", "z"), ("y", "z")]
    axes = [fig.add_subplot(2, 2, i + 2) for i in range(3)]
    for ax, (a, b) in zip(axes, planes):
        ax.plot(ref[a + "_d"], ref[b + "_d"], "k--", lw=1, label="reference")
    for name in PAPER:
        if name in logs:
            log = logs[name]
            ax3.plot(log["x"], log["y"], log["z"], color=STYLE[name], lw=1, label=name)
            for ax, (a, b) in zip(axes, planes):
                ax.plot(log[a], log[b], color=STYLE[name], lw=1, label=name)
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m, down)")
    ax3.invert_zaxis()
    ax3.legend(fontsize=7)
    for ax, (a, b) in zip(axes, planes):
        ax.set_xlabel(f"{a} (m)")
        ax.set_ylabel(f"{b} (m)")
        ax.grid(alpha=0.3)
    fig.suptitle("Case 1 helix: tracks (cf. paper Fig. 4)")
    return _save(fig, path)


def _four_axes(logs: dict[str, RunLog], series, labels, title: str, path: Path,
               style_axis, lw: float) -> Path:
    """One panel per axis, the paper's three controllers overlaid: ``series(log)`` gives the
    four curves of a run, ``style_axis(ax)`` scales a panel."""
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    for name in PAPER:
        if name in logs:
            for ax, y in zip(axes, series(logs[name])):
                ax.plot(logs[name]["t"], y, color=STYLE[name], lw=lw, label=name)
    for ax, label in zip(axes, labels):
        ax.set_ylabel(label)
        style_axis(ax)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=3)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title)
    return _save(fig, path)


def fig5_errors(logs: dict[str, RunLog], path: Path) -> Path:
    """Per-axis tracking errors (paper Fig. 5)."""
    def errors(log):
        return [log["x_d"] - log["x"], log["y_d"] - log["y"], log["z_d"] - log["z"],
                np.vectorize(ssa)(log["psi_d"] - log["psi"])]
    return _four_axes(logs, errors, ("x error (m)", "y error (m)", "z error (m)",
                                     "psi error (rad)"),
                      "Case 1: tracking errors (cf. paper Fig. 5); y range clipped to +-0.3",
                      path, lambda ax: ax.set_ylim(-0.3, 0.3), 0.8)


def fig6_thrust(logs: dict[str, RunLog], path: Path) -> Path:
    """Demanded force and moment on the four axes (paper Fig. 6)."""
    return _four_axes(logs, lambda log: [log[c] for c in ("X", "Y", "Z", "N")],
                      ("X (N)", "Y (N)", "Z (N)", "N (N m)"),
                      "Case 1: tau (cf. paper Fig. 6; symlog: paper gains chatter at 1 kHz, "
                      "erratum 8.12)", path, lambda ax: ax.set_yscale("symlog", linthresh=100),
                      0.5)


def fig8_current(fig8: dict[float, RunLog], path: Path) -> Path:
    """Observer estimate against the true current, OSMC on the comb (paper Fig. 8)."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for speed in sorted(fig8):
        log = fig8[speed]
        for ax, (true, est) in zip(axes, (("vc_n", "vch_n"), ("vc_e", "vch_e"),
                                          ("vc_d", "vch_d"))):
            line, = ax.plot(log["t"], log[true], lw=1.2, label=f"{speed:g} m/s true")
            ax.plot(log["t"], log[est], "--", color=line.get_color(), lw=1,
                    label=f"{speed:g} m/s observed")
    for ax, label in zip(axes, ("north (m/s)", "east (m/s)", "down (m/s)")):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Case 2: current observer (Eq. 38) vs true current (cf. paper Fig. 8)")
    return _save(fig, path)


def fig9_rmse(case2: dict, path: Path) -> Path:
    """Tracking RMSE against current speed (paper Fig. 9)."""
    fig, ax = plt.subplots(figsize=(8, 5))
    for name, values in case2["rmse_m"].items():
        ax.semilogy(case2["currents_mps"], values, "o-", color=STYLE.get(name), label=name)
    ax.set_xlabel("current speed (m/s)")
    ax.set_ylabel("RMSE (m)")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title("Case 2 comb: RMSE vs current (cf. paper Fig. 9)")
    return _save(fig, path)


def write_all(out: Path, logs: dict[str, RunLog], case2: dict | None,
              fig8: dict[float, RunLog]) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = [fig4_track(logs, out / "fig4_track.png"), fig5_errors(logs, out / "fig5_errors.png"),
             fig6_thrust(logs, out / "fig6_thrust.png")]
    if case2 is not None:
        paths.append(fig9_rmse(case2, out / "fig9_rmse.png"))
        if fig8:
            paths.append(fig8_current(fig8, out / "fig8_current.png"))
    return paths

"""rov-plot: the figures of a logged run (``rov-sitl --log RUN_DIR``).

    rov-plot runs/comb                      # writes runs/comb/run.png
    rov-plot runs/comb --out comb.png

Six panels: the planned path (reference) against the true and the estimated track from above
(east right, north up) and in depth over time; the position errors over time (reference - truth
per axis and in 3-D, estimate - truth in 3-D); heading; the thrust of each thruster; the
estimated against the true ocean current.

Inputs, columns read by name: ``sitl.npz`` (truth: t, x, y, z, psi, vc_n, vc_e, f0.. the
thrusters' actual thrust) and ``autopilot.npz`` (t, the estimate x, y, z, psi, the reference
x_d, y_d, z_d, psi_d, the current estimate vch_n, vch_e, f0.. the allocated thrust). The truth
is interpolated onto the autopilot's ticks. Without those two, ``run.npz`` (the launcher's
join: t, truth, reference, estimate, current, current_estimate, tau) is plotted instead, with
tau in place of the thrusters and no heading.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from gcs_scripts import figures

MAX_POINTS = 20000


class PlotError(RuntimeError):
    pass


def _load(path: Path) -> dict:
    try:
        with np.load(path) as f:
            if "data" in f.files and "columns" in f.files:
                data, cols = f["data"], [str(c) for c in f["columns"]]
                if data.ndim != 2 or data.shape[1] != len(cols):
                    raise PlotError(f"{path}: 'data' has shape {data.shape}, "
                                    f"'columns' names {len(cols)} columns")
                return {c: data[:, i] for i, c in enumerate(cols)}
            return {k: f[k] for k in f.files}
    except (OSError, ValueError) as e:
        raise PlotError(f"{path}: cannot read: {e}") from None


def _col(d: dict, name: str, path: Path) -> np.ndarray:
    if name not in d:
        have = ", ".join(list(d)[:30])
        raise PlotError(f"{path}: no column '{name}' (it has: {have})")
    return np.asarray(d[name], dtype=float)


def _thrusters(d: dict) -> list[str]:
    names = [c for c in d if c.startswith("f") and c[1:].isdigit()]
    return sorted(names, key=lambda c: int(c[1:]))


def load_run(run_dir) -> dict:
    """The series to plot, on one time base: t, ref/truth/est (N x 3), psi_ref/psi/psi_est
    (or None), current/current_est (N x 2), thrust {name: array} (or tau), source."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise PlotError(f"{run_dir}: no such run folder (rov-sitl --log {run_dir} makes one)")
    sitl_p, ap_p, run_p = (run_dir / n for n in ("sitl.npz", "autopilot.npz", "run.npz"))
    if sitl_p.exists() and ap_p.exists():
        truth, ap = _load(sitl_p), _load(ap_p)
        t_tr = _col(truth, "t", sitl_p)
        t = _col(ap, "t", ap_p)
        if len(t) == 0 or len(t_tr) == 0:
            raise PlotError(f"{run_dir}: empty log")

        def tr(name):
            return np.interp(t, t_tr, _col(truth, name, sitl_p))

        xyz = ("x", "y", "z")
        psi_true = np.interp(t, t_tr, np.unwrap(_col(truth, "psi", sitl_p)))
        thrust = {n: (t_tr, _col(truth, n, sitl_p)) for n in _thrusters(truth)}
        commanded = {n: (t, _col(ap, n, ap_p)) for n in _thrusters(ap)}
        return dict(
            t=t, source=f"{sitl_p.name} + {ap_p.name}",
            ref=np.column_stack([_col(ap, k + "_d", ap_p) for k in xyz]),
            truth=np.column_stack([tr(k) for k in xyz]),
            est=np.column_stack([_col(ap, k, ap_p) for k in xyz]),
            psi_ref=_col(ap, "psi_d", ap_p), psi=psi_true, psi_est=_col(ap, "psi", ap_p),
            current=np.column_stack([tr("vc_n"), tr("vc_e")]),
            current_est=np.column_stack([_col(ap, "vch_n", ap_p), _col(ap, "vch_e", ap_p)]),
            thrust=thrust, thrust_cmd=commanded, tau=None)
    if run_p.exists():
        r = _load(run_p)
        t = _col(r, "t", run_p)

        def arr(name, width):
            if name not in r:
                raise PlotError(f"{run_p}: no array '{name}' (it has: {', '.join(r)})")
            a = np.asarray(r[name], dtype=float)
            if a.ndim != 2 or a.shape[1] < width or a.shape[0] != len(t):
                raise PlotError(f"{run_p}: '{name}' has shape {a.shape}, expected "
                                f"({len(t)}, {width})")
            return a[:, :width]

        return dict(t=t, source=run_p.name, ref=arr("reference", 3), truth=arr("truth", 3),
                    est=arr("estimate", 3), psi_ref=None, psi=None, psi_est=None,
                    current=arr("current", 2), current_est=arr("current_estimate", 2),
                    thrust={}, thrust_cmd={}, tau=arr("tau", 4))
    missing = [p.name for p in (sitl_p, ap_p) if not p.exists()]
    raise PlotError(f"{run_dir}: missing {' and '.join(missing)} (and no run.npz): "
                    f"rov-sitl --log {run_dir} writes them")


def _thin(*arrays, n=MAX_POINTS):
    k = max(1, len(arrays[0]) // n)
    return [a[::k] for a in arrays]


def plot_run(run_dir, out=None, title: str | None = None) -> Path:
    run_dir = Path(run_dir)
    d = load_run(run_dir)
    out = Path(out) if out is not None else run_dir / "run.png"
    t, ref, tru, est = d["t"], d["ref"], d["truth"], d["est"]
    err = ref - tru
    e3 = np.linalg.norm(err, axis=1)
    est_e3 = np.linalg.norm(est - tru, axis=1)
    rmse = float(np.sqrt(np.mean(e3 ** 2)))
    est_rmse = float(np.sqrt(np.mean(est_e3 ** 2)))

    fig, axs = figures.pyplot().subplots(2, 3, figsize=(17, 9.5))
    (a_top, a_depth, a_err), (a_psi, a_thr, a_cur) = axs
    _track(a_top, a_depth, *_thin(t, ref, tru, est))
    te, ex, e3t, ee3 = _thin(t, err, e3, est_e3)
    for k, name in enumerate("xyz"):
        a_err.plot(te, ex[:, k], lw=0.8, label=f"{name}_d - {name}")
    a_err.plot(te, e3t, "k", lw=1.2, label=f"|reference - true| (RMSE {rmse:.3f} m)")
    a_err.plot(te, ee3, "C1", lw=0.8, ls=":", label=f"|estimate - true| (RMSE {est_rmse:.3f} m)")
    a_err.set_xlabel("t (s)")
    a_err.set_ylabel("m")
    a_err.set_title("position errors")
    a_err.legend(fontsize=7)
    _heading(a_psi, d)
    _thrust(a_thr, d)
    _current(a_cur, d)
    for ax in axs.flat:
        ax.grid(alpha=0.3)
    figures.save(fig, out, title or f"{run_dir.name}: {t[-1] - t[0]:.1f} s, RMSE {rmse:.4f} m "
                 f"(from {d['source']})", 100)
    return out


def _track(a_top, a_depth, tt, rr, uu, ee) -> None:
    """Reference, true and estimated track: from above, and depth over time."""
    a_top.plot(rr[:, 1], rr[:, 0], "k--", lw=1.2, label="reference (planned)")
    a_top.plot(uu[:, 1], uu[:, 0], "C0", lw=1.2, label="true")
    a_top.plot(ee[:, 1], ee[:, 0], "C1", lw=0.8, alpha=0.8, label="estimated")
    a_top.plot(uu[0, 1], uu[0, 0], "k^", ms=6)
    a_top.set_xlabel("east (m)")
    a_top.set_ylabel("north (m)")
    a_top.set_aspect("equal", adjustable="datalim")
    a_top.set_title("track, top view")
    a_top.legend(fontsize=8)

    a_depth.plot(tt, rr[:, 2], "k--", lw=1.2, label="reference")
    a_depth.plot(tt, uu[:, 2], "C0", lw=1.2, label="true")
    a_depth.plot(tt, ee[:, 2], "C1", lw=0.8, alpha=0.8, label="estimated")
    a_depth.invert_yaxis()
    a_depth.set_xlabel("t (s)")
    a_depth.set_ylabel("depth (m)")
    a_depth.set_title("depth")
    a_depth.legend(fontsize=8)


def _heading(a_psi, d: dict) -> None:
    t = d["t"]
    if d["psi"] is not None:
        tp, pr, pt, pe = _thin(t, np.degrees(np.unwrap(d["psi_ref"])), np.degrees(d["psi"]),
                               np.degrees(np.unwrap(d["psi_est"])))
        a_psi.plot(tp, pr, "k--", lw=1.2, label="reference")
        a_psi.plot(tp, pt, "C0", lw=1.2, label="true")
        a_psi.plot(tp, pe, "C1", lw=0.8, alpha=0.8, label="estimated")
        a_psi.set_ylabel("heading (deg, unwrapped)")
        a_psi.set_title("heading")
        a_psi.legend(fontsize=8)
    else:
        a_psi.text(0.5, 0.5, "no heading in run.npz", ha="center", va="center",
                   transform=a_psi.transAxes)
        a_psi.set_title("heading")
    a_psi.set_xlabel("t (s)")


def _thrust(a_thr, d: dict) -> None:
    """Each thruster's actual and allocated thrust, or tau when the run has no thrusters."""
    if d["thrust"]:
        for k, (name, (tn, f)) in enumerate(d["thrust"].items()):
            tn, f = _thin(tn, f)
            a_thr.plot(tn, f, color=f"C{k % 10}", lw=0.8, label=f"thruster {name[1:]}")
        for k, (name, (tn, f)) in enumerate(d["thrust_cmd"].items()):
            tn, f = _thin(tn, f)
            a_thr.plot(tn, f, color=f"C{k % 10}", lw=0.6, ls=":", alpha=0.7)
        a_thr.set_ylabel("thrust (N); dotted: allocated")
        a_thr.set_title("thrust per thruster")
        a_thr.legend(fontsize=7, ncol=2)
    elif d["tau"] is not None:
        tn, tau = _thin(d["t"], d["tau"])
        for k, name in enumerate(("X (N)", "Y (N)", "Z (N)", "N (N m)")):
            a_thr.plot(tn, tau[:, k], lw=0.8, label=name)
        a_thr.set_ylabel("tau")
        a_thr.set_title("commanded force and moment (run.npz has no thrusters)")
        a_thr.legend(fontsize=7)
    a_thr.set_xlabel("t (s)")


def _current(a_cur, d: dict) -> None:
    tc, cu, ce = _thin(d["t"], d["current"], d["current_est"])
    a_cur.plot(tc, cu[:, 0], "C0", lw=1.2, label="true north")
    a_cur.plot(tc, cu[:, 1], "C2", lw=1.2, label="true east")
    a_cur.plot(tc, ce[:, 0], "C0", lw=0.8, ls="--", label="estimated north")
    a_cur.plot(tc, ce[:, 1], "C2", lw=0.8, ls="--", label="estimated east")
    a_cur.set_xlabel("t (s)")
    a_cur.set_ylabel("m/s")
    a_cur.set_title("ocean current")
    a_cur.legend(fontsize=7)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="rov-plot", description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", metavar="RUN_DIR", help="folder written by rov-sitl --log")
    ap.add_argument("--out", metavar="FILE.png", help="default RUN_DIR/run.png")
    ap.add_argument("--title")
    a = ap.parse_args(argv)
    try:
        out = plot_run(a.run_dir, a.out, a.title)
    except PlotError as e:
        print(f"rov-plot: {e}", file=sys.stderr)
        return 2
    print(f"rov-plot: wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

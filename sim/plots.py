"""Figures of a run (matplotlib, Agg backend) and its CSV time series.

* ``fig6_contact_trajectories.png`` — Figure 6: the contact coordinates α_o = (u, v)
  of every finger on the ball (degrees, MLS sphere chart) and the contact location α_f
  on the fingertip;
* ``fig7_desired_forces.png`` — Figure 7: the Grasping Force Generator's x_i in the
  contact frames C_i (f_t1, f_t2, f_n[, m_n]);
* ``fig8_measured_forces.png`` — Figure 8: the simulator's contact forces in the same
  frames;
* ``quality.png`` — grasp quality f(α_o) (eq. 8 for two fingers, normalised by its
  antipodal optimum 4ρ²) and the antipodal error;
* ``object_error.png`` — object position (and orientation) error from the commanded
  trajectory.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _force_labels(n: int) -> list[str]:
    return ["f_t1 (N)", "f_t2 (N)", "f_n (N)", "m_n (N·m)"][:n]


def _forces_figure(plt, t, x, title):
    n = x.shape[2]
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.9 * n + 0.6), sharex=True)
    for j, ax in enumerate(np.atleast_1d(axes)):
        for i in range(x.shape[1]):
            ax.plot(t, x[:, i, j], label=f"finger {i + 1}")
        ax.set_ylabel(_force_labels(n)[j])
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(loc="best", fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def write_plots(series: dict[str, np.ndarray], out: Path, quality_optimal: float | None) -> list[str]:
    """Write the PNG figures into ``out``; returns their file names."""
    plt = _pyplot()
    t = series["time"]
    names = []

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for i in range(series["alpha_o"].shape[1]):
        axes[0].plot(t, np.degrees(series["alpha_o"][:, i, 0]), label=f"finger {i + 1}")
        axes[1].plot(t, np.degrees(series["alpha_o"][:, i, 1]), label=f"finger {i + 1}")
        axes[2].plot(t, 1000 * series["alpha_f"][:, i, 0], label=f"finger {i + 1}: α_f,1")
        axes[2].plot(t, 1000 * series["alpha_f"][:, i, 1], "--", label=f"finger {i + 1}: α_f,2")
    axes[0].set_ylabel("u_o (deg)")
    axes[1].set_ylabel("v_o (deg)")
    axes[2].set_ylabel("α_f (mm or rad·10³)")
    axes[2].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    fig.suptitle("Contact trajectories on the object (Figure 6)")
    fig.tight_layout()
    fig.savefig(out / "fig6_contact_trajectories.png", dpi=110)
    plt.close(fig)
    names.append("fig6_contact_trajectories.png")

    for key, name, title in (("x_desired", "fig7_desired_forces.png", "Desired grasping forces x_i in C_i (Figure 7)"),
                             ("x_measured", "fig8_measured_forces.png", "Measured grasping forces in C_i (Figure 8)")):
        fig = _forces_figure(plt, t, series[key], title)
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        names.append(name)

    has_antipodal = "antipodal_error_deg" in series
    fig, axes = plt.subplots(2 if has_antipodal else 1, 1, figsize=(7, 5 if has_antipodal else 3), sharex=True)
    axes = np.atleast_1d(axes)
    if quality_optimal:
        axes[0].plot(t, series["quality"] / quality_optimal)
        axes[0].set_ylabel("f / 4ρ²")
    else:
        axes[0].plot(t, series["quality"])
        axes[0].set_ylabel("grasp quality f")
    if has_antipodal:
        axes[1].plot(t, series["antipodal_error_deg"])
        axes[1].axhline(1.0, color="k", lw=0.8, ls=":")
        axes[1].set_ylabel("antipodal error (deg)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Grasp quality")
    fig.tight_layout()
    fig.savefig(out / "quality.png", dpi=110)
    plt.close(fig)
    names.append("quality.png")

    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    axes[0].plot(t, 1000 * series["object_position_error"])
    axes[0].set_ylabel("position error (mm)")
    axes[1].plot(t, series["object_rotation_error_deg"])
    axes[1].set_ylabel("orientation error (deg)")
    axes[1].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle("Object error from the commanded trajectory")
    fig.tight_layout()
    fig.savefig(out / "object_error.png", dpi=110)
    plt.close(fig)
    names.append("object_error.png")
    return names


def write_csv(series: dict[str, np.ndarray], path: Path) -> None:
    """One row per control tick; per-finger columns are suffixed ``_<finger>``."""
    t = series["time"]
    k = series["alpha_o"].shape[1] if len(t) else 0
    columns: list[tuple[str, np.ndarray]] = [("time_s", t)]
    for j, axis in enumerate("xyz"):
        columns.append((f"object_{axis}_m", series["object_position"][:, j]))
    for j, axis in enumerate("xyz"):
        columns.append((f"target_{axis}_m", series["target_position"][:, j]))
    columns += [("object_position_error_m", series["object_position_error"]),
                ("object_rotation_error_deg", series["object_rotation_error_deg"]),
                ("quality", series["quality"])]
    if "antipodal_error_deg" in series:
        columns.append(("antipodal_error_deg", series["antipodal_error_deg"]))
    labels = ["ft1", "ft2", "fn", "mn"]
    for i in range(k):
        s = f"_{i + 1}"
        columns += [(f"u_o_deg{s}", np.degrees(series["alpha_o"][:, i, 0])),
                    (f"v_o_deg{s}", np.degrees(series["alpha_o"][:, i, 1])),
                    (f"alpha_f1{s}", series["alpha_f"][:, i, 0]), (f"alpha_f2{s}", series["alpha_f"][:, i, 1]),
                    (f"psi_deg{s}", np.degrees(series["psi"][:, i]))]
        for j in range(series["x_desired"].shape[2]):
            columns.append((f"x_desired_{labels[j]}{s}", series["x_desired"][:, i, j]))
        for j in range(series["x_measured"].shape[2]):
            columns.append((f"x_measured_{labels[j]}{s}", series["x_measured"][:, i, j]))
        columns += [(f"normal_force_N{s}", series["normal_force"][:, i]),
                    (f"tangential_force_N{s}", series["tangential_force"][:, i]),
                    (f"friction_ratio{s}", series["friction_ratio"][:, i]),
                    (f"slip_m{s}", series["slip"][:, i])]
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow([name for name, _ in columns])
        for row in range(len(t)):
            writer.writerow([_fmt(values[row]) for _, values in columns])


def _fmt(value) -> str:
    value = float(value)
    return repr(value) if math.isfinite(value) else str(value)

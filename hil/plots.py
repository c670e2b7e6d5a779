"""Figures of runs: ride height, sprung acceleration, force and floor C_L against time."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from hil.loop.simulation import SimResult

FIA_ACCEL_GUIDELINE_G = 0.6
"""Repeated vertical accelerations above this are harmful to the driver (study, 3.2)."""

_MAX_POINTS = 20_000

RUN_DPI = 110
"""Resolution of the run figures [dots per inch]."""


def save_figure(fig: Figure, path: Path, *, dpi: int = RUN_DPI) -> Path:
    """Lay ``fig`` out, write it to ``path`` (creating its folder), close it; return ``path``.

    Every figure of the project is written here: the runs, the onset sweep, the Bode
    plots, the campaign's and the report's figures.
    """
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def drawn_samples(t_s: np.ndarray, window_s: tuple[float, float] | None = None) -> slice:
    """The samples to draw: those inside ``window_s`` (all by default), decimated to about
    20 000 points."""
    i0, i1 = (0, t_s.size) if window_s is None else np.searchsorted(t_s, window_s)
    return slice(int(i0), int(i1), max(1, int(i1 - i0) // _MAX_POINTS))


def plot_runs(runs: Sequence[tuple[str, SimResult]], path: Path, *, title: str,
              window_s: tuple[float, float] | None = None) -> Path:
    """Plot runs of the same scenario on shared axes and write a PNG.

    Parameters
    ----------
    runs : sequence of (label, SimResult)
        E.g. ``[("closed loop", r1), ("open loop", r0)]``.
    path : pathlib.Path
        Output file (``.png``).
    title : str
        Figure title.
    window_s : (float, float), optional
        Only this span of time [s] (a zoom); by default the whole run.
    """
    fig, axes = plt.subplots(5, 1, figsize=(11, 12), sharex=True)
    first = runs[0][1]
    z_stall = first.config.plant.aero.z_stall_m
    g = first.config.plant.car.g
    for label, r in runs:
        s = drawn_samples(r.t_s, window_s)
        t = r.t_s[s]
        axes[0].plot(t, r.floor_height_m[s] * 1e3, lw=0.8, label=label)
        axes[1].plot(t, r.sprung_accel_mps2[s] / g, lw=0.8, label=label)
        axes[2].plot(t, r.force_n[s] / 1e3, lw=0.8, label=label)
        axes[3].plot(t, r.floor_cl[s], lw=0.8, label=label)
    s = drawn_samples(first.t_s, window_s)
    axes[4].plot(first.t_s[s], first.speed_mps[s] * 3.6, color="k", lw=0.8)
    axes[0].axhline(z_stall * 1e3, color="r", ls="--", lw=0.8, label="z_stall")
    for sign in (1, -1):
        axes[1].axhline(sign * FIA_ACCEL_GUIDELINE_G, color="r", ls="--", lw=0.8)
    pre_roll = first.config.pre_roll_s
    for ax in axes:
        if pre_roll > 0:
            ax.axvspan(0, pre_roll, color="0.9", zorder=0)
        ax.grid(True, lw=0.3)
    if window_s is not None:
        axes[0].set_xlim(*window_s)
    axes[0].set_ylabel("floor height [mm]")
    axes[1].set_ylabel("sprung accel. [g]")
    axes[2].set_ylabel("actuator force [kN]")
    axes[3].set_ylabel("floor C_L [-]")
    calm = first.config.environment.wind.calm  # with wind the aero's speed is the airspeed
    axes[4].set_ylabel("speed [km/h]" if calm else "airspeed [km/h]")
    axes[4].set_xlabel("time [s] (grey: run-up and hold before the trace)")
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    return save_figure(fig, path)


def plot_onset(speeds_kmh: np.ndarray, amplitudes_g: np.ndarray, path: Path) -> Path:
    """Open-loop acceleration amplitude against constant speed (the onset sweep)."""
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(speeds_kmh, amplitudes_g, "o-")
    ax.axhline(FIA_ACCEL_GUIDELINE_G, color="r", ls="--", lw=0.8, label="0.6 g FIA guideline")
    ax.set_xlabel("constant speed [km/h]")
    ax.set_ylabel("open-loop sprung accel. amplitude [g]")
    ax.grid(True, lw=0.3)
    ax.legend()
    return save_figure(fig, path)


def plot_discretisation(ctrl: object, dc: object, path: Path) -> Path:
    """Bode plots of the controller, continuous against discrete, from each sensor to force."""
    from firmware_model.design import ControllerDesign
    from firmware_model.discretise import DiscreteController
    from firmware_model.loop_analysis import (
        compensator,
        continuous_compensator,
        freq_response,
        tilde_realisation,
    )

    assert isinstance(ctrl, ControllerDesign) and isinstance(dc, DiscreteController)
    r = tilde_realisation(dc, acc_lsb_mps2=0.5e-3 * ctrl.params.car.g, pot_lsb_m=1e-5)
    f = np.logspace(-1, np.log10(0.5 / dc.ts), 400)
    hc = freq_response(continuous_compensator(ctrl), f, ts=None)[:, 0, :]
    hd = freq_response(compensator(r), f, ts=dc.ts)[:, 0, :]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for col, (name, unit) in enumerate((("accelerometer", "N/(m/s^2)"), ("potentiometer", "N/m"))):
        axes[0, col].semilogx(f, 20 * np.log10(np.abs(hc[:, col])), label="continuous")
        axes[0, col].semilogx(f, 20 * np.log10(np.abs(hd[:, col])), "--",
                              label=f"discrete, Ts = {dc.ts * 1e6:.0f} us")
        axes[1, col].semilogx(f, np.degrees(np.angle(hc[:, col])))
        axes[1, col].semilogx(f, np.degrees(np.angle(hd[:, col])), "--")
        axes[0, col].set_title(f"controller: {name} to force")
        axes[0, col].set_ylabel(f"|H| [dB re 1 {unit}]")
        axes[1, col].set_ylabel("phase [deg]")
        axes[1, col].set_xlabel("frequency [Hz]")
        for ax in axes[:, col]:
            ax.grid(True, which="both", lw=0.3)
    axes[0, 0].legend()
    return save_figure(fig, path)

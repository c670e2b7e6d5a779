"""Figures of the half-car: a run's ride heights, heave, pitch and speed; the onset sweep."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from firmware_model.tuning import SensorSet
from hil.plots import FIA_ACCEL_GUIDELINE_G, drawn_samples, plt, save_figure
from plant_sim.half_run import Log

if TYPE_CHECKING:
    from hil.half.simulation import HalfResult
    from hil.study.half_car import HalfOnsetPoint


def plot_half_run(r: HalfResult, path: Path) -> Path:
    """The run's front, rear and effective floor heights, heave acceleration, pitch and
    airspeed against time; write a PNG."""
    fig, axes = plt.subplots(4, 1, figsize=(11, 10), sharex=True)
    s = drawn_samples(r.t_s)
    t, log = r.t_s[s], r.log[s]
    axes[0].plot(t, log[:, Log.FRONT_RIDE] * 1e3, lw=0.8, label="front axle")
    axes[0].plot(t, log[:, Log.REAR_RIDE] * 1e3, lw=0.8, label="rear axle")
    axes[0].plot(t, log[:, Log.FLOOR_HEIGHT] * 1e3, lw=0.8, label="effective (stall)")
    axes[0].axhline(r.car.floor.z_stall_m * 1e3, color="r", ls="--", lw=0.8, label="z_stall")
    axes[1].plot(t, log[:, Log.HEAVE_ACCEL] / r.car.g, lw=0.8, color="k")
    for sign in (1, -1):
        axes[1].axhline(sign * FIA_ACCEL_GUIDELINE_G, color="r", ls="--", lw=0.8)
    axes[2].plot(t, log[:, Log.PITCH] * 1e3, lw=0.8, color="k")
    axes[3].plot(t, log[:, Log.AIRSPEED] * 3.6, lw=0.8, color="k")
    pre_roll = r.config.pre_roll_s
    for ax in axes:
        ax.axvspan(0, pre_roll, color="0.9", zorder=0)
        ax.grid(True, lw=0.3)
    axes[0].set_ylabel("floor height [mm]")
    axes[0].legend(loc="best", fontsize=8)
    axes[1].set_ylabel("heave accel. [g]")
    axes[2].set_ylabel("pitch [mrad] (nose down +)")
    axes[3].set_ylabel("airspeed [km/h]")
    axes[3].set_xlabel("time [s] (grey: run-up and hold before the trace)")
    lasers = (", a laser at each axle" if r.config.sensor_set is SensorSet.ACC_POT_LASER
              else "")
    loop = f"closed loop (float MIMO design{lasers})" if r.config.closed_loop else "open loop"
    fig.suptitle(f"half-car, {loop}: {r.config.profile.description}")
    return save_figure(fig, path)


def plot_half_onset(points: list[HalfOnsetPoint], path: Path) -> Path:
    """Heave acceleration and pitch amplitudes against constant speed (the onset sweep)."""
    v = np.array([p.speed_kmh for p in points])
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax.plot(v, [p.metrics["heave_accel_amplitude_g"] for p in points], "o-")
    ax.axhline(FIA_ACCEL_GUIDELINE_G, color="r", ls="--", lw=0.8, label="0.6 g FIA guideline")
    ax.set_ylabel("peak heave accel. [g]")
    ax.legend()
    ax2.plot(v, [p.metrics["pitch_amplitude_mrad"] for p in points], "o-")
    ax2.set_ylabel("pitch ± [mrad]")
    ax2.set_xlabel("constant speed [km/h]")
    for a in (ax, ax2):
        a.grid(True, lw=0.3)
    return save_figure(fig, path)

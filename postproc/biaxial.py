"""The strength of a biaxial test (scenario=biaxial), from its exported history alone.

The shear's samples (history.csv rows with an axial strain) carry the axial strain eps_a, the
lateral strain eps_l, the volumetric strain eps_v (compression positive), sigma_1 and sigma_3
[N/m], the stress ratio (sigma_1 - sigma_3)/(sigma_1 + sigma_3) and the inertial number
(rollpack.scenarios.biaxial). From them:

* ``sin_phi_peak``: the largest stress ratio after smoothing it by a running mean over
  PEAK_WINDOW of axial strain (a small box's stress ratio jumps as force chains buckle; the
  unsmoothed maximum would measure the largest jump, not the strength);
* ``sin_phi_cs``: the mean stress ratio over the critical-state window, the last CS_WINDOW of
  axial strain before the shear's end (``cs_window`` gives its bounds), with its standard
  deviation over the window;
* ``phi_peak_deg``, ``phi_cs_deg``: asin of those;
* ``dilatancy_angle_peak_deg``: psi with sin(psi) = -d(eps_v)/d(gamma), gamma = eps_a - eps_l, the
  slope of a straight line through eps_v against gamma over PEAK_WINDOW centred on the peak
  (positive: the sample dilates there);
* ``volume_fraction_cs``, ``coordination_number_cs``: the means over the critical-state window
  (Z as history.csv counts it, 2M/N over all disks, rattlers included);
* ``sigma_3_mean``, ``sigma_3_std``: how well the side walls held the confining stress, and
  ``inertial_number_max``.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

#: axial strain [-] over which the stress ratio is smoothed to find the peak, and over which the
#: dilatancy at the peak is fitted
PEAK_WINDOW = 0.02
#: the critical-state window: the last CS_WINDOW [-] of axial strain
CS_WINDOW = 0.1

COLUMNS = ("axial_strain", "lateral_strain", "volumetric_strain", "sigma_1", "sigma_3", "stress_ratio",
           "volume_fraction", "coordination_number", "inertial_number")


def shear_rows(history: pd.DataFrame) -> pd.DataFrame:
    """The shear's samples, in order: the rows of history.csv with an axial strain."""
    if "axial_strain" not in history.columns:
        return history.iloc[0:0]
    return history[np.isfinite(pd.to_numeric(history["axial_strain"], errors="coerce"))].reset_index(drop=True)


def _asin_deg(x: float) -> float:
    return math.degrees(math.asin(x)) if math.isfinite(x) and -1 <= x <= 1 else math.nan


def strength(shear: pd.DataFrame) -> dict:
    """The measures of the module docstring from the shear's samples (shear_rows)."""
    nan = math.nan
    out = dict(sin_phi_peak=nan, sin_phi_cs=nan, sin_phi_cs_std=nan, phi_peak_deg=nan, phi_cs_deg=nan,
               axial_strain_peak=nan, dilatancy_angle_peak_deg=nan, volume_fraction_cs=nan,
               coordination_number_cs=nan, sigma_3_mean=nan, sigma_3_std=nan, inertial_number_max=nan,
               cs_window=[nan, nan], n_shear_samples=int(len(shear)))
    if len(shear) < 3:
        return out
    ea = shear["axial_strain"].to_numpy(float)
    ratio = shear["stress_ratio"].to_numpy(float)
    step = float(np.median(np.diff(ea)))
    width = max(1, int(round(PEAK_WINDOW / step))) if step > 0 else 1
    smooth = pd.Series(ratio).rolling(width, center=True, min_periods=1).mean().to_numpy()
    k = int(np.nanargmax(smooth))
    end = float(ea[-1])
    cs = ea >= end - CS_WINDOW
    gamma = ea - shear["lateral_strain"].to_numpy(float)
    ev = shear["volumetric_strain"].to_numpy(float)
    near = np.abs(ea - ea[k]) <= 0.5 * PEAK_WINDOW
    if near.sum() >= 3 and np.ptp(gamma[near]) > 0:
        slope = stats.linregress(gamma[near], ev[near]).slope
        out["dilatancy_angle_peak_deg"] = _asin_deg(float(np.clip(-slope, -1, 1)))
    out.update(sin_phi_peak=float(smooth[k]), axial_strain_peak=float(ea[k]),
               sin_phi_cs=float(np.mean(ratio[cs])), sin_phi_cs_std=float(np.std(ratio[cs], ddof=1)) if cs.sum() > 1
               else nan,
               volume_fraction_cs=float(shear.loc[cs, "volume_fraction"].mean()),
               coordination_number_cs=float(shear.loc[cs, "coordination_number"].mean()),
               sigma_3_mean=float(shear["sigma_3"].mean()), sigma_3_std=float(shear["sigma_3"].std()),
               inertial_number_max=float(shear["inertial_number"].max()),
               cs_window=[float(end - CS_WINDOW), end])
    out["phi_peak_deg"] = _asin_deg(out["sin_phi_peak"])
    out["phi_cs_deg"] = _asin_deg(out["sin_phi_cs"])
    return out


def shear_table(shear: pd.DataFrame) -> pd.DataFrame:
    """shear.csv: the shear's curves, with units in the headers."""
    units = dict(axial_strain="axial_strain", lateral_strain="lateral_strain", volumetric_strain="volumetric_strain",
                 sigma_1="sigma_1_N_per_m", sigma_3="sigma_3_N_per_m", stress_ratio="stress_ratio",
                 volume_fraction="volume_fraction", coordination_number="coordination_number",
                 inertial_number="inertial_number")
    return shear[list(COLUMNS)].rename(columns=units)

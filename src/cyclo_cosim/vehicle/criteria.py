"""Pass criteria of the paper's mission (issue 4), checked on a result DataFrame.

A run passes when it
1. visits every waypoint: the vehicle path comes within ``wp_tol`` (1.0 m) of each, in 3-D;
2. lands within ``land_tol`` (0.5 m) of the landing waypoint, with a vertical touchdown speed
   <= ``v_touch_max`` (0.5 m/s). Touchdown = the first ground contact (z <= ``z_contact``)
   after the highest point of the flight; the touchdown speed is the largest descent rate over
   the ``window`` seconds before it (the plant zeroes vz at contact, so the sample at contact
   says nothing);
3. keeps |roll|, |pitch| <= ``tilt_max`` (pi/6) while in aerial mode;
4. never goes below z = 0 (beyond ``z_tol``);
5. reaches the end: the FSM's ``done`` flag is 1 at the last sample and the vehicle is within
   ``wp_tol`` of the last waypoint.
``check`` returns one row per criterion: name, value, limit, passed.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .columns import Columns, fsm_module_attr


def mission_waypoints():
    """The FSM's waypoint list (models_src/fsm.py WAYPOINTS of the active project) and the
    landing waypoint index. Without them every criterion would be NaN: an error instead."""
    from .. import paths
    from ..errors import CosimError

    waypoints = fsm_module_attr("WAYPOINTS", None)
    if not waypoints:
        raise CosimError(f"mission criteria: the project {paths.ROOT} has no "
                         "models_src/fsm.py with WAYPOINTS (use --project DIR)")
    return [tuple(map(float, w)) for w in waypoints], 5


def check(df: pd.DataFrame, cols: Columns | None = None, waypoints=None, landing_index=5,
          wp_tol=1.0, land_tol=0.5, v_touch_max=0.5, tilt_max=math.pi / 6, z_tol=1e-9,
          z_contact=1e-6, window=0.1) -> pd.DataFrame:
    cols = cols or Columns()
    if waypoints is None:
        waypoints, landing_index = mission_waypoints()
    t = df[cols.time].to_numpy(dtype=float)
    p = df[list(cols.position)].to_numpy(dtype=float)
    vz = df[cols.velocity[2]].to_numpy(dtype=float)
    rows = []

    def add(name, value, limit, passed):
        rows.append({"criterion": name, "value": float(value), "limit": float(limit),
                     "passed": bool(passed)})

    for k, wp in enumerate(waypoints):
        d = float(np.min(np.linalg.norm(p - np.asarray(wp), axis=1)))
        add(f"waypoint {k} {tuple(round(c, 3) for c in wp)}: closest approach (m)", d, wp_tol,
            d <= wp_tol)

    z = p[:, 2]
    top = int(np.argmax(z))
    contact = np.nonzero(z[top:] <= z_contact)[0]
    if waypoints and contact.size and z[top] > z_contact:
        i = top + int(contact[0])
        land = np.asarray(waypoints[landing_index])
        d = float(np.linalg.norm(p[i] - land))
        win = (t >= t[i] - window - 1e-12) & (t < t[i])
        v_td = float(max(0.0, -vz[win].min())) if win.any() else math.nan
        add(f"touchdown at t={t[i]:.2f} s: distance to landing waypoint (m)", d, land_tol,
            d <= land_tol)
        add("touchdown vertical speed (m/s)", v_td, v_touch_max, v_td <= v_touch_max)
    else:
        add("touchdown (m)", math.nan, land_tol, False)

    aerial = df[cols.mode].to_numpy() == 2
    att = df[list(cols.attitude[:2])].to_numpy(dtype=float)[aerial]
    tilt = float(np.abs(att).max()) if att.size else 0.0
    add("max |roll|, |pitch| in aerial mode (rad)", tilt, tilt_max, tilt <= tilt_max)
    add("min altitude (m)", float(z.min()), 0.0, z.min() >= -z_tol)

    done = cols.done in df.columns and float(df[cols.done].iloc[-1]) == 1.0
    d_end = float(np.linalg.norm(p[-1] - np.asarray(waypoints[-1]))) if waypoints else math.nan
    add("reached the end: distance to last waypoint with done = 1 (m)",
        d_end if done else math.inf, wp_tol, done and d_end <= wp_tol)
    return pd.DataFrame(rows)


def passed(table: pd.DataFrame) -> bool:
    return bool(table["passed"].all())

"""Estimation error of a run with the EKF (models_src/estimator.py): RMSE and NEES per mode.

Why here: a sweep metric (``call:cyclo_cosim.vehicle.estimation:metrics``) and the robust
mission's report need the same figures from a result table that records the truth ``bus.*``,
the estimate ``est.*`` and its covariance ``est.P_*`` (scenarios/mission_realistic.toml).

Per mode (``fsm.mode`` 1 terrestrial, 2 aerial, 3 aquatic) and over the whole run:
- RMSE of the 3-D position error, the 3-D velocity error and the yaw error (wrapped);
- mean NEES of the position, velocity and attitude blocks (3 degrees of freedom each, the
  block's covariance from ``P_*`` diagonal + in-block off-diagonals); a consistent filter has
  mean 3. The attitude error is the filter's own error definition, the body-frame rotation
  vector 2 vec(q_est^* (x) q_true).
Missing columns are an error naming them (a plausible figure from the wrong columns is worse
than none).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

MODES = {1: "terrestrial", 2: "aerial", 3: "aquatic"}
BLOCKS = {"pos": (("x", "y", "z"), ("xy", "xz", "yz")),
          "vel": (("vx", "vy", "vz"), ("vxvy", "vxvz", "vyvz")),
          "att": (("thx", "thy", "thz"), ("thxy", "thxz", "thyz"))}


def _need(df, cols):
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise KeyError(f"estimation metrics: the result has no column(s) {', '.join(missing)} "
                       "(record bus.*, est.* and est.P_*; see scenarios/mission_realistic.toml)")
    return df[cols].to_numpy(dtype=float)


def _qmul(a, b):
    w1, v1, w2, v2 = a[:, :1], a[:, 1:], b[:, :1], b[:, 1:]
    return np.hstack([w1 * w2 - np.sum(v1 * v2, axis=1, keepdims=True),
                      w1 * v2 + w2 * v1 + np.cross(v1, v2)])


def errors(df: pd.DataFrame, est="est", truth="bus") -> dict:
    """Per-sample error vectors: position, velocity (truth - estimate), attitude (rad)."""
    p = _need(df, [f"{truth}.{a}" for a in "xyz"]) - _need(df, [f"{est}.{a}" for a in "xyz"])
    v = (_need(df, [f"{truth}.v{a}" for a in "xyz"])
         - _need(df, [f"{est}.v{a}" for a in "xyz"]))
    qt = _need(df, [f"{truth}.q{a}" for a in "wxyz"])
    qe = _need(df, [f"{est}.q{a}" for a in "wxyz"]) * [1, -1, -1, -1]
    dq = _qmul(qe, qt)
    att = 2 * dq[:, 1:] * np.sign(dq[:, :1] + (dq[:, :1] == 0))
    yaw = _need(df, [f"{truth}.yaw"])[:, 0] - _need(df, [f"{est}.yaw"])[:, 0]
    return {"pos": p, "vel": v, "att": att, "yaw": np.arctan2(np.sin(yaw), np.cos(yaw))}


def nees(df: pd.DataFrame, err: dict, est="est") -> dict:
    """NEES per sample of each block (pos, vel, att)."""
    out = {}
    for block, (diag, off) in BLOCKS.items():
        P = np.zeros((len(df), 3, 3))
        for i, n in enumerate(diag):
            P[:, i, i] = _need(df, [f"{est}.P_{n}"])[:, 0]
        for n, (i, j) in zip(off, ((0, 1), (0, 2), (1, 2))):
            P[:, i, j] = P[:, j, i] = _need(df, [f"{est}.P_{n}"])[:, 0]
        e = err[block]
        out[block] = np.einsum("ki,ki->k", e, np.linalg.solve(P, e[..., None])[..., 0])
    return out


def table(df: pd.DataFrame, settle: float = 1.0) -> pd.DataFrame:
    """One row per mode (+ 'all'): samples, RMSE pos/vel/yaw, mean NEES pos/vel/att.
    The first ``settle`` seconds (the filter's initial transient) are left out."""
    keep = df["time"].to_numpy(dtype=float) >= settle
    df = df[keep].reset_index(drop=True)
    err = errors(df)
    ne = nees(df, err)
    mode = _need(df, ["fsm.mode"])[:, 0]
    rows = []
    for name, sel in [(MODES[k], mode == k) for k in MODES] + [("all", np.ones(len(df), bool))]:
        if not sel.any():
            continue
        rows.append({"mode": name, "samples": int(sel.sum()),
                     "rmse_pos_m": float(np.sqrt(np.mean(np.sum(err["pos"][sel] ** 2, 1)))),
                     "rmse_vel_mps": float(np.sqrt(np.mean(np.sum(err["vel"][sel] ** 2, 1)))),
                     "rmse_yaw_rad": float(np.sqrt(np.mean(err["yaw"][sel] ** 2))),
                     "nees_pos": float(ne["pos"][sel].mean()),
                     "nees_vel": float(ne["vel"][sel].mean()),
                     "nees_att": float(ne["att"][sel].mean())})
    return pd.DataFrame(rows)


def metrics(df: pd.DataFrame) -> dict:
    """Sweep metric hook: ``call:cyclo_cosim.vehicle.estimation:metrics`` ->
    ``est_<mode>_<figure>`` for every mode present (figures of ``table``)."""
    out = {}
    for row in table(df).to_dict("records"):
        for k, v in row.items():
            if k not in ("mode", "samples"):
                out[f"est_{row['mode']}_{k}"] = float(v)
    return out

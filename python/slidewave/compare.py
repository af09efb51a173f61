"""Goodness of fit of a simulated series against a measured one."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _native


def compare(
    obs_t: Any,
    obs_v: Any,
    sim_t: Any,
    sim_v: Any,
    *,
    time_scale: float = 1.0,
    value_scale: float = 1.0,
    time_shift: float = 0.0,
    fit_lag: bool = False,
) -> dict[str, Any]:
    """Statistics of a simulated series against a measured one, as ``slidewave compare``.

    The simulated series is mapped by t' = t·time_scale + time_shift, v' = v·value_scale and
    interpolated linearly at the measured times inside its range; pairs with a NaN on either
    side are skipped. Returns ``n`` (pairs used), ``r`` (Pearson), ``mae``, ``rmse``,
    ``nse`` (Nash–Sutcliffe, 1 − Σ(s − o)²/Σ(o − ō)²) and ``nrmse`` (RMSE / (max o − min o));
    with ``fit_lag`` also ``lag`` (the lag in ±25 % of the measured duration that minimises
    the RMSE) and ``lagged`` (the statistics at it). Array-likes of any shape are flattened.

    Raises ValueError when fewer than two points overlap, or the lengths differ.
    """

    def f64(x: Any) -> list[float]:
        return np.asarray(x, dtype=np.float64).ravel().tolist()

    return _native.compare(
        f64(obs_t), f64(obs_v), f64(sim_t), f64(sim_v), time_scale, value_scale, time_shift, fit_lag
    )

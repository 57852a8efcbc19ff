"""Static equilibrium of a settled tow, checked node by node: a conservation check independent of
the static solver's own iteration (used by the static-envelope and deep-tow tests).

At rest every free node ``j`` balances its external force ``F_j`` (weight, buoyancy, drag in the
steady flow; ``tow_sim.cable_dynamics.compute_forces`` at zero velocity) against the tensions of
its two links along their unit tangents: ``F_j + T_j t_j - T_{j-1} t_{j-1} = 0`` (N).
"""

from __future__ import annotations

import numpy as np

from tow_sim.cable_dynamics import compute_forces
from tow_sim.tow_model import TowModel


def equilibrium_residual(model: TowModel) -> float:
    """max_j |F_j + T_j t_j - T_{j-1} t_{j-1}| / max T over the free nodes (dimensionless)."""
    x, L, T = model.node_positions, model.link_lengths, model.tensions
    n = L.size
    F = np.zeros_like(x)
    compute_forces(x, np.zeros_like(x), L, 0.0, model._par, model._prof_d, model._prof_f,
                   np.zeros(3), F, np.zeros((n + 1, 3, 3)), np.empty((n + 1, 3, 3)))
    t = np.diff(x, axis=0) / L[:, None]
    res = F.copy()
    res[:-1] += T[:, None] * t
    res[1:] -= T[:, None] * t
    return float(np.max(np.linalg.norm(res[1:], axis=1)) / np.max(T))

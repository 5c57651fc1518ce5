"""The static modal ROM of a structure built from a structure file, one basis per support.

For support s, the lowest modes Phi of K(1) phi = omega^2 M phi on its free DOFs,
mass-normalised (Phi^T M Phi = I), reduce

    K(k) u = sum_j a_j b_j + (m g_m) p_pos + g w

to K_r(k) q = Phi^T f with K_r(k) = Phi^T K_0 Phi + sum_i k_i Phi^T K_i Phi (exactly affine
in the multipliers; diag(omega^2) at k = 1), and the sensors read y = (S Phi) q. Loads are
kept per unit of their input: ``load_modal`` per newton of amplitude, ``position_modal``
per newton of the point mass's weight, ``self_weight_modal`` per m/s^2.

The modes come from SLEPc (``modal.lowest_modes``, shift-and-invert at 0 with LU), or from
LAPACK's dense solver when more than a third of the spectrum is asked for (SLEPc's
subspace would then be most of the model).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True)
class StructureStaticROM:
    """Shapes: S supports, n modes, m outputs, L loads, P mass positions, G stiffness groups."""

    supports: tuple[str, ...]
    omega2: np.ndarray  # (S, n) rad^2/s^2 at k = 1
    stiffness_base: np.ndarray  # (S, n, n) Phi^T K_0 Phi
    stiffness_groups: np.ndarray  # (S, G, n, n) Phi^T K_i Phi
    load_modal: np.ndarray  # (S, n, L) per newton
    position_modal: np.ndarray  # (S, n, P) per newton of weight
    self_weight_modal: np.ndarray  # (S, n) per m/s^2
    output_matrix: np.ndarray  # (S, m, n)
    outputs: tuple[str, ...]
    loads: tuple[str, ...] = ()
    positions: tuple[str, ...] = ()
    groups: tuple[str, ...] = ()
    group_ranges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (G, 2)
    metadata: dict = field(default_factory=dict, compare=False)

    @property
    def n_modes(self) -> int:
        return self.omega2.shape[1]

    def stiffness(self, support: int, multipliers: np.ndarray | None = None) -> np.ndarray:
        k = np.ones(len(self.groups)) if multipliers is None else np.asarray(multipliers, dtype=float)
        return self.stiffness_base[support] + np.tensordot(k, self.stiffness_groups[support], axes=1)

    def response(self, support: int, forces: np.ndarray, multipliers: np.ndarray | None = None) -> np.ndarray:
        """Sensor outputs (m, c) for modal right-hand sides ``forces`` (n, c) under ``support``."""
        q = np.linalg.solve(self.stiffness(support, multipliers), forces)
        return self.output_matrix[support] @ q

    def right_hand_sides(self, support: int, amplitudes, weight: float, gravity: float) -> np.ndarray:
        """Modal forces (n, L + P + 1): each load alone at its amplitude (N), the mass's weight (N) at each
        position, the self-weight at ``gravity`` (m/s^2) -- the validation's cases."""
        return np.concatenate(
            [
                self.load_modal[support] * np.asarray(amplitudes)[None, :],
                self.position_modal[support] * weight,
                gravity * self.self_weight_modal[support][:, None],
            ],
            axis=1,
        )

    def truncated(self, n: int) -> StructureStaticROM:
        """The same ROM on its first ``n`` modes."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(
            omega2=self.omega2[:, :n],
            stiffness_base=self.stiffness_base[:, :n, :n],
            stiffness_groups=self.stiffness_groups[:, :, :n, :n],
            load_modal=self.load_modal[:, :n],
            position_modal=self.position_modal[:, :n],
            self_weight_modal=self.self_weight_modal[:, :n],
            output_matrix=self.output_matrix[:, :, :n],
        )
        return StructureStaticROM(**values)

    def save(self, path: str | Path) -> None:
        arrays = {f.name: np.asarray(getattr(self, f.name)) for f in fields(self) if f.name != "metadata"}
        with open(path, "wb") as file:
            np.savez(file, kind=np.array(type(self).__name__), metadata=np.array(json.dumps(self.metadata)), **arrays)

    @classmethod
    def load(cls, path: str | Path) -> StructureStaticROM:
        with np.load(path, allow_pickle=False) as data:
            if str(data["kind"]) != cls.__name__:
                raise ValueError(f"{path} holds a {data['kind']}, not a {cls.__name__}")
            values = {f.name: data[f.name] for f in fields(cls) if f.name != "metadata"}
            metadata = json.loads(str(data["metadata"]))
        for name in ("supports", "outputs", "loads", "positions", "groups"):
            values[name] = tuple(map(str, values[name]))
        return cls(**values, metadata=metadata)


def support_modes(stiffness: sp.spmatrix, mass: sp.spmatrix, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` lowest mass-normalised modes of a supported (non-singular) model."""
    size = stiffness.shape[0]
    count = min(count, size - 1)
    if 3 * count > size:
        import scipy.linalg

        # eigh normalises the modes to modes^T M modes = I
        return scipy.linalg.eigh(stiffness.toarray(), mass.toarray(), subset_by_index=[0, count - 1])
    from fmu_build.modal import lowest_modes

    return lowest_modes(stiffness, mass, count)


def reduce_support(model, inputs, support: int, count: int) -> dict[str, np.ndarray]:
    """The arrays of one support's basis of ``count`` modes (rows of StructureStaticROM's fields)."""
    free = inputs.free(support, model.n_dofs)
    K = model.stiffness()
    omega2, phi = support_modes(K[free][:, free], model.mass[free][:, free], count)
    full = np.zeros((model.n_dofs, phi.shape[1]))
    full[free] = phi

    def project(matrix: sp.spmatrix) -> np.ndarray:
        reduced = full.T @ (matrix @ full)
        return 0.5 * (reduced + reduced.T)

    return {
        "omega2": omega2,
        "stiffness_base": project(model.stiffness_base),
        "stiffness_groups": np.stack([project(m) for m in model.stiffness_groups.values()])
        if model.stiffness_groups
        else np.zeros((0, len(omega2), len(omega2))),
        "load_modal": phi.T @ inputs.load_vectors[free],
        "position_modal": phi.T @ inputs.position_vectors[free],
        "self_weight_modal": phi.T @ inputs.self_weight[free],
        "output_matrix": inputs.output_rows[:, free] @ phi,
    }

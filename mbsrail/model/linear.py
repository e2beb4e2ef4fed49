"""The vehicle linearised about centred running on the design alignment: what every engine's
``linearize`` returns (:func:`mbsrail.linearize`), and its modes.

Coordinates (21 for the seed's vehicle; any body table's, ``LinearModel.layout``): the 17
displacements of :data:`mbsrail.core.coordinates.DOF_NAMES` followed by the 4 wheelset spin angles theta_j
(theta_j' = omega_j, the spin-rate perturbation of eq. 3.3c). Nothing depends on theta itself,
so the last 4 columns of K are zero.

    M p'' + C p' + K p = B0 zeta + B1 zeta' + B2 zeta''        p = [q (17), theta (4)]

State form (38 states, the reference engine's [q, q', omega]; theta dropped because it feeds
nothing): x' = A x + E0 zeta + E1 zeta' + E2 zeta'' with zeta (4,) the alignment under each
wheelset and its time derivatives. The input matrices are what the frequency-domain engine needs;
engines that cannot provide them leave them ``None``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mbsrail.core.coordinates import SEED_LAYOUT, Layout


def coord_names(lay: Layout) -> tuple[str, ...]:
    """[q, theta]: the displacements, then each wheelset's spin angle."""
    return lay.dof_names + tuple(n.replace("/omega", "/theta") for n in lay.spin_names)


def state_names(lay: Layout) -> tuple[str, ...]:
    """[q, q', omega], the reference engine's state."""
    return lay.dof_names + tuple(f"{n}'" for n in lay.dof_names) + lay.spin_names


COORD_NAMES = coord_names(SEED_LAYOUT)  # the seed's
STATE_NAMES = state_names(SEED_LAYOUT)


@dataclass(frozen=True)
class Modes:
    """Eigenvalues of A with one of each complex-conjugate pair (Im >= 0), sorted by frequency.

    ``vectors[:, k]`` is the state-space eigenvector (38,) of ``eigenvalues[k]``, normalised so
    that its largest displacement component is 1 (real, positive)."""

    eigenvalues: np.ndarray
    vectors: np.ndarray
    n_dof: int = SEED_LAYOUT.n_dof  # the displacements lead each vector

    @property
    def frequency_hz(self) -> np.ndarray:
        """Damped frequency Im(lambda)/2pi [Hz] (0 for real eigenvalues)."""
        return self.eigenvalues.imag / (2 * np.pi)

    @property
    def natural_frequency_hz(self) -> np.ndarray:
        """|lambda|/2pi [Hz]."""
        return np.abs(self.eigenvalues) / (2 * np.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        """-Re(lambda)/|lambda| (negative: unstable)."""
        mag = np.abs(self.eigenvalues)
        return np.where(mag > 0, -self.eigenvalues.real / np.where(mag > 0, mag, 1.0), 0.0)

    @property
    def shapes(self) -> np.ndarray:
        """Displacement part (n_dof, n) of the eigenvectors."""
        return self.vectors[:self.n_dof]

    def __len__(self) -> int:
        return int(self.eigenvalues.size)


@dataclass(frozen=True)
class LinearModel:
    speed_kmh: float
    engine: str
    M: np.ndarray  # (21, 21)
    C: np.ndarray  # (21, 21)
    K: np.ndarray  # (21, 21)
    A: np.ndarray  # (38, 38)
    E: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (38, 4) each: zeta, zeta', zeta''
    coord_names: tuple[str, ...] = None  # type: ignore[assignment]  # default: the layout's
    state_names: tuple[str, ...] = None  # type: ignore[assignment]
    info: dict = field(default_factory=dict)
    layout: Layout = SEED_LAYOUT

    def __post_init__(self) -> None:
        if self.coord_names is None:
            object.__setattr__(self, "coord_names", coord_names(self.layout))
        if self.state_names is None:
            object.__setattr__(self, "state_names", state_names(self.layout))

    @property
    def dof_names(self) -> tuple[str, ...]:
        return self.coord_names

    def eigen(self) -> Modes:
        """Eigenvalues and eigenvectors of A (the 4 spin-rate modes included; they are real)."""
        lam, vec = np.linalg.eig(self.A)
        return modes_of(lam, vec, self.layout.n_dof)


def modes_of(lam: np.ndarray, vec: np.ndarray, n_dof: int) -> Modes:
    """:class:`Modes` of a state matrix's eigen-decomposition ``np.linalg.eig(A) = (lam, vec)``
    (of :meth:`LinearModel.eigen`, or one an engine has already computed): one of each conjugate
    pair, sorted by frequency, each vector scaled so its largest of the first ``n_dof``
    (displacement) components is 1."""
    keep = lam.imag >= -1e-9 * np.maximum(1.0, np.abs(lam))
    lam, vec = lam[keep], vec[:, keep]
    lam = np.where(np.abs(lam.imag) <= 1e-9 * np.maximum(1.0, np.abs(lam)), lam.real + 0j, lam)
    order = np.lexsort((np.abs(lam), np.abs(lam.imag)))
    lam, vec = lam[order], vec[:, order]
    disp = vec[:n_dof]
    big = np.argmax(np.abs(disp), axis=0)
    scale = disp[big, np.arange(disp.shape[1])]
    scale = np.where(np.abs(scale) > 0, scale, 1.0)
    return Modes(eigenvalues=lam, vectors=vec / scale, n_dof=n_dof)


def second_order_form(A: np.ndarray, mass: np.ndarray, J_yw: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, C, K) in the coordinates [q, theta] (21 for the seed) from the state matrix A of
    [q, q', omega] (38): p'' = [q''; omega'] = -M^-1 (C p' + K p), with theta's K columns zero."""
    nq = mass.size
    nw = A.shape[0] - 2 * nq
    M = np.diag(np.concatenate([mass, np.full(nw, J_yw)]))
    rows = A[nq:]  # [q''; omega'] as functions of [q, q', omega]
    K = np.zeros((nq + nw, nq + nw))
    K[:, :nq] = -M @ rows[:, :nq]
    C = -M @ rows[:, nq:]
    return M, C, K


def state_matrix(M: np.ndarray, C: np.ndarray, K: np.ndarray, lay: Layout = SEED_LAYOUT) -> np.ndarray:
    """The state matrix A of [q, q', omega] from (M, C, K) in [q, theta] (theta dropped)."""
    nq = lay.n_dof
    Minv = np.linalg.inv(M)
    A = np.zeros((lay.n_state, lay.n_state))
    A[:nq, nq:2 * nq] = np.eye(nq)
    A[nq:, :nq] = -(Minv @ K)[:, :nq]
    A[nq:, nq:] = -(Minv @ C)
    return A

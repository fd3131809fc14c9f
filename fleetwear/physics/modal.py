"""Modal parameters of the wheel's lateral mode (Dong & Cao 2022, eqs. 16-21).

References
----------
.. [1] Dong, Y.; Cao, S. Machines 2022, 10, 608, doi:10.3390/machines10080608.
"""
from dataclasses import dataclass

import numpy as np
import scipy.linalg


def modal_stiffness(modal_mass_kg, natural_frequency_hz):
    """``K = M ω²`` with ``ω = 2π fn`` (eq. 20 of [1]_) [N/m].

    With the paper's fn = 580.56 Hz and M = 383 kg this gives 5.096e9 N/m; the paper
    prints 5.07e9 N/m (see ``docs/model.md``).
    """
    return np.asarray(modal_mass_kg, dtype=float) * (2.0 * np.pi * np.asarray(natural_frequency_hz)) ** 2


def modal_damping(modal_mass_kg, natural_frequency_hz, damping_ratio):
    """``C = 2 ξ ω M = 2 ξ sqrt(K M)`` (eq. 20 of [1]_) [N·s/m]."""
    return 2.0 * np.asarray(damping_ratio) * 2.0 * np.pi * np.asarray(natural_frequency_hz) * modal_mass_kg


@dataclass(frozen=True)
class ModalDecomposition:
    """Result of :func:`decouple_modes`; arrays indexed by mode, lowest frequency first.

    Attributes
    ----------
    natural_frequency_hz : ndarray  [Hz]
    modal_mass_kg : ndarray          Mi = φiᵀ M φi (eq. 19) [kg]
    modal_damping_n_s_per_m : ndarray  Ci = φiᵀ C φi (eq. 19) [N·s/m]
    modal_stiffness_n_per_m : ndarray  Ki = φiᵀ K φi (eq. 19) [N/m]
    damping_ratio : ndarray          ζi = Ci / (2 ωi Mi) (eq. 20) [-]
    participation_factor : ndarray   γi of eq. 18: {I} = Σ φi γi [-]
    mode_shapes : ndarray            columns φi, scaled so that max |φi| = 1 [-]
    """

    natural_frequency_hz: np.ndarray
    modal_mass_kg: np.ndarray
    modal_damping_n_s_per_m: np.ndarray
    modal_stiffness_n_per_m: np.ndarray
    damping_ratio: np.ndarray
    participation_factor: np.ndarray
    mode_shapes: np.ndarray


def decouple_modes(mass_matrix_kg, damping_matrix_n_s_per_m, stiffness_matrix_n_per_m):
    """Decouple ``M Ü + C U̇ + K U = −M I üb`` into modal coordinates (eqs. 16-21 of [1]_).

    Solves the generalised eigenproblem ``K φ = ω² M φ``. Modes are scaled so that their
    largest component is 1 (the convention of a CAE modal report), which fixes Mi, Ci, Ki
    up to the ratios ``Ki/Mi = ωi²`` and ``Ci/Mi = 2 ζi ωi`` of eq. 20. C is assumed to be
    modally orthogonal (proportional damping), as in [1]_; off-diagonal modal damping is
    dropped.

    Parameters
    ----------
    mass_matrix_kg, damping_matrix_n_s_per_m, stiffness_matrix_n_per_m : array_like (n, n)
        Symmetric lumped matrices [kg], [N·s/m], [N/m].

    Returns
    -------
    ModalDecomposition
    """
    M = np.asarray(mass_matrix_kg, dtype=float)
    C = np.asarray(damping_matrix_n_s_per_m, dtype=float)
    K = np.asarray(stiffness_matrix_n_per_m, dtype=float)
    omega2, phi = scipy.linalg.eigh(K, M)
    phi = phi / phi[np.argmax(np.abs(phi), axis=0), np.arange(phi.shape[1])]
    Mi = np.einsum("ji,jk,ki->i", phi, M, phi)
    Ci = np.einsum("ji,jk,ki->i", phi, C, phi)
    Ki = np.einsum("ji,jk,ki->i", phi, K, phi)
    omega = np.sqrt(np.clip(omega2, 0.0, None))
    gamma = phi.T @ M @ np.ones(M.shape[0]) / Mi
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = Ci / (2.0 * omega * Mi)
    return ModalDecomposition(omega / (2 * np.pi), Mi, Ci, Ki, zeta, gamma, phi)

import numpy as np
import scipy.linalg
from _dynamics_reference import hand_stiffness, numpy_model_like, solid_disc_config, solid_disc_pair

from jaxgear._dynamics._helical_pair import HelicalPairDynamics
from jaxgear._dynamics._modal import campbell, linear_matrices, modes


def _model():
    # an independent float64 study of this model: mean mesh stiffness 6e8 N/m, solid-disc
    # inertias, bearing damping ratio 0.03
    return HelicalPairDynamics(
        solid_disc_pair(), hand_stiffness(cos=(0.0,), sin=(0.0,)), 10000.0, 20.0
    )


def test_modes_match_published_study_and_scipy():
    model = _model()
    m = modes(model)
    np.testing.assert_allclose(m.frequencies, [455, 512, 3400, 4064, 8500], rtol=0.01)
    np.testing.assert_allclose(np.asarray(m.mesh_energy_share)[[2, 4]], [0.08, 0.92], atol=0.01)
    # independent: generalised eigenproblem of the numpy statement's matrices
    ref = numpy_model_like(model, solid_disc_config())
    K = np.diag(np.r_[ref.kb, 0.0]) + ref.k_mean * np.outer(ref.g, ref.g)
    M = np.diag(ref.mass)
    omega2 = scipy.linalg.eigh(K, M, eigvals_only=True)
    np.testing.assert_allclose(m.frequencies, np.sqrt(omega2) / (2 * np.pi), rtol=1e-10)
    shapes = np.asarray(m.shapes)
    np.testing.assert_allclose(shapes.T @ M @ shapes, np.eye(5), atol=1e-10)


def test_damping_ratios_match_complex_eigenvalues():
    mass, damping, stiffness = (np.asarray(a) for a in linear_matrices(_model()))
    state = np.block(
        [
            [np.zeros((5, 5)), np.eye(5)],
            [-np.linalg.solve(mass, stiffness), -np.linalg.solve(mass, damping)],
        ]
    )
    eig = np.linalg.eigvals(state)
    eig = eig[eig.imag > 0]
    eig = eig[np.argsort(np.abs(eig))]
    zeta = -eig.real / np.abs(eig)
    # light, nearly proportional damping: the modal-projection ratios are close
    np.testing.assert_allclose(modes(_model()).damping_ratios, zeta, rtol=0.05)


def test_campbell_crossings():
    model = _model()
    data = campbell(model, speeds=np.linspace(0, 16000, 9), orders=(1, 2))
    f = np.asarray(modes(model).frequencies)
    np.testing.assert_allclose(data.crossings, 60 * f[None, :] / (np.array([1, 2])[:, None] * 21))
    np.testing.assert_allclose(data.order_frequencies[1, -1], 2 * 21 * 16000 / 60)
    # the 3.4 kHz mode is met by the mesh frequency near 9,700 rpm (an independent float64
    # study of this model)
    assert 9600 < float(data.crossings[0, 2]) < 9800

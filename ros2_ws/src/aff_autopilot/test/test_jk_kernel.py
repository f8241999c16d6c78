"""The compiled JK core gives the bits of its Python source, and numpy's products to rounding."""

import numpy as np
import pytest

from aff_autopilot import jk_kernel
from aff_autopilot.jk_autopilot import JkAutopilot, JkParams, JkPlantModel, TrajectoryCommand
from aff_common import compiled
from aff_sim.helicopter import HelicopterModel, load_params, trim, vehicle_state


def test_fma_helpers_are_their_exact_fma_chains_and_numpys_products_to_rounding():
    """
    The FMA forms give the bits of their exact-arithmetic source, and numpy's to rounding.

    ``py_func`` runs the same chain with the exact rational FMA, so compiled and Python agree
    bit for bit on any CPU. numpy's products go to OpenBLAS, whose kernel (and so whether and
    in what order it fuses) depends on the CPU: there they agree within
    ``compiled.dot_rounding_bound``, never by the bit.
    """
    rng = np.random.default_rng(11)
    out, exact = np.empty(3), np.empty(3)
    for _ in range(3000):
        a, b = rng.normal(size=3) * rng.uniform(0.01, 100.0), rng.normal(size=3)
        m = rng.normal(size=(3, 3))
        got = compiled.dot3(*a.tolist(), *b.tolist())
        assert got == compiled.dot3.py_func(*a.tolist(), *b.tolist())
        assert abs(got - float(a @ b)) <= compiled.dot_rounding_bound(a, b)
        for func, matrix in ((compiled.matvec3, m), (compiled.matvec3_t, m.T)):
            func(m, b, out)
            func.py_func(m, b, exact)
            assert out.tolist() == exact.tolist()
            for i in range(3):
                assert abs(out[i] - float(matrix[i] @ b)) <= compiled.dot_rounding_bound(
                    matrix[i], b)
    # The exact Python FMA rounds once: 1 + 2^-52 squared minus 1 keeps the 2^-104 term.
    e = 2.0 ** -52
    assert compiled.fma(1.0 + e, 1.0 + e, -1.0) == 2 * e + e * e
    assert (1.0 + e) * (1.0 + e) - 1.0 == 2 * e


def test_dot_rounding_bound_is_tight_enough_to_catch_a_wrong_term():
    """A product that drops or doubles one term is far outside the bound."""
    rng = np.random.default_rng(13)
    for _ in range(1000):
        a, b = rng.normal(size=3), rng.normal(size=3)
        bound = compiled.dot_rounding_bound(a, b)
        assert 0.0 < bound < 1e-14 * float(np.abs(a * b).sum())
        dropped = compiled.dot3(a[0], a[1], 0.0, b[0], b[1], b[2])
        assert abs(dropped - float(a @ b)) > bound or abs(a[2] * b[2]) < bound


def test_matrix_vector_product_is_its_exact_form_and_numpys_to_rounding():
    rng = np.random.default_rng(12)
    for _ in range(2000):
        m, x = rng.normal(size=(3, 3)), rng.normal(size=3)
        d = np.diag(rng.normal(size=3))
        for matrix, diagonal in ((m, False), (d, True)):
            got = jk_kernel._matvec(matrix, diagonal, *x.tolist())
            assert got == jk_kernel._matvec.py_func(matrix, diagonal, *x.tolist())
            for i in range(3):
                assert abs(got[i] - float(matrix[i] @ x)) <= compiled.dot_rounding_bound(
                    matrix[i], x)
        # A diagonal matrix's product has one nonzero term a row: exact in every form.
        assert list(jk_kernel._matvec(d, True, *x.tolist())) == (d @ x).tolist()


def test_compiled_core_matches_its_python_source_bit_for_bit(monkeypatch):
    if compiled.numba is None:
        pytest.skip('numba not installed: the core runs as Python')
    jk_kernel.warm_up()   # its own call of the core comes before the recording (run alone too)
    seen = []
    core = jk_kernel.core

    def recording(s, *args):
        seen.append((s.copy(), args))
        return core(s, *args)
    monkeypatch.setattr(jk_kernel, 'core', recording)
    model = HelicopterModel(load_params('rmax'))
    autopilot = JkAutopilot(JkParams(), JkPlantModel.from_helicopter(model))
    command = TrajectoryCommand((40.0, -25.0, -8.0), (6.0, 0.0, 0.0), heading=2.5)
    x = trim(model).state
    for k in range(300):   # 3 s at 100 Hz
        x = model.step(x, autopilot.step(k * 0.01, 0.01, command, vehicle_state(x)), 0.01)
    assert len(seen) == 300
    guarded = 0
    for s, (cst, speeds, controls, rolls, pitches, mats, _) in seen[::8]:
        outs = []
        for func in (core, core.py_func):
            o = np.zeros(jk_kernel.N_O)
            func(s, cst, speeds, controls, rolls, pitches, mats, o)
            outs.append(o.tobytes())
        assert outs[0] == outs[1]
        guarded += o[jk_kernel.O_GUARD] != 0.0
    assert guarded > 0   # the wind-up guard's branch was flown too

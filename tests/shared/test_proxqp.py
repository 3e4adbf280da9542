"""proxsuite's solvers repeat exactly: fresh solvers, one problem, one solution to the bit."""

import numpy as np

from vaeloco.shared.proxqp import proxqp


def _problem(seed: int = 0):
    rng = np.random.default_rng(seed)
    n, n_eq, n_in = 30, 12, 20  # the size of a four-foot WBC problem
    m = rng.standard_normal((n, n))
    return (m @ m.T + np.eye(n), rng.standard_normal(n), rng.standard_normal((n_eq, n)),
            rng.standard_normal(n_eq), rng.standard_normal((n_in, n)), -np.ones(n_in),
            np.ones(n_in))


def test_fresh_solvers_give_one_solution_to_the_bit():
    problem = _problem()
    solutions, solvers = set(), []
    for _ in range(20):  # kept alive, so every solver's workspace lies elsewhere on the heap
        qp = proxqp.dense.QP(30, 12, 20)
        qp.settings.eps_abs = 1e-6
        qp.settings.eps_rel = 0.0
        qp.init(*problem)
        qp.solve()
        assert qp.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
        solutions.add(qp.results.x.tobytes())
        solvers.append(qp)
    assert len(solutions) == 1, f"{len(solutions)} different solutions of one problem"


def test_the_portable_build_is_the_one_loaded():
    import proxsuite

    assert proxsuite._submodule.__name__ == "proxsuite.proxsuite_pywrap"

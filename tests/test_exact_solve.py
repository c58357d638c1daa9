"""smcvs.scenarios._exact_solve: a run's start without LAPACK, the same under other BLAS kernels."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from smcvs.scenarios._exact_solve import solve
from smcvs.errors import ParameterError, SingularityError


def test_solve_agrees_with_lapack_and_is_exact_where_it_can_be():
    rng = np.random.default_rng(3)
    for n in (1, 2, 6, 9):
        A = rng.standard_normal((n, n)) + n * np.eye(n)
        b = rng.standard_normal(n)
        x = solve(A, b)
        assert np.allclose(x, np.linalg.solve(A, b), rtol=1e-12, atol=1e-13)
        assert np.abs(A @ x - b).max() < 1e-13 * n
    # a permuted diagonal of powers of two: every operation is exact, and the pivots swap rows
    P = np.array([[0.0, 0.0, 4.0], [0.5, 0.0, 0.0], [0.0, 2.0, 0.0]])
    assert solve(P, [8.0, 1.0, -6.0]).tolist() == [2.0, -3.0, 2.0]


def test_solve_refuses_bad_input_by_name():
    with pytest.raises(SingularityError, match="J_s at q\\(0\\) is singular"):
        solve([[1.0, 2.0], [2.0, 4.0]], [1.0, 1.0], "J_s at q(0)")
    with pytest.raises(ParameterError, match="J"):
        solve(np.ones((3, 2)), np.ones(3), "J")
    with pytest.raises(ParameterError, match="b"):
        solve(np.eye(3), np.ones(2))
    with pytest.raises(ParameterError, match="finite"):
        solve(np.eye(2), [1.0, np.nan])


_START = """
import sys
import numpy as np
from smcvs.scenarios.paper import build_run, get_scenario
from smcvs.study.claims import perturbations
from smcvs.study.reproduce import member_scenario
out = []
for task in ("positioning", "tracking"):
    for c in ("smc-acc-pinv", "smc-jerk-pinv"):
        for d in perturbations(3):
            s = build_run(member_scenario(get_scenario(task), d), c)
            out += [s.plant.q, s.plant.qd, s.plant.qdd]
sys.stdout.write(np.concatenate(out).tobytes().hex())
"""


def _start_under(coretype: str) -> str:
    env = {**os.environ, "OPENBLAS_CORETYPE": coretype}
    return subprocess.run([sys.executable, "-c", _START], env=env, check=True, text=True,
                          capture_output=True, cwd=Path(__file__).parent).stdout


def _has_avx512() -> bool:
    try:
        return "avx512f" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64") or not _has_avx512(),
                    reason="needs an x86-64 CPU with AVX-512 to run OpenBLAS's SkylakeX kernels")
def test_the_start_on_the_surface_is_the_same_under_other_blas_kernels():
    # OpenBLAS picks its kernels per CPU; forcing two of them stands for two machines. With
    # np.linalg.pinv the start differed (q'(0) by 5e-24, q''(0) by 1e-16 on this AMD EPYC) and
    # three verdicts of smcvs reproduce changed; the start must now be the same bytes.
    assert _start_under("Haswell") == _start_under("SkylakeX")

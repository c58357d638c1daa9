"""Theorem 1 checked on the paper's runs: do the switching gains meet eqs. 13 and 22?

Along a recorded run of an SMC the constraint obeys ``phi' = L_f phi + L_g phi u`` (eq. 14).
With the pseudoinverse law ``L_g phi u = -sign(phi) u+`` exactly (full-rank ``J_s``), so the
drift is recovered from the samples as

    L_f phi(t_k) ~= (phi_{k+1} - phi_k) / Ts + sign(phi_k) u+            (first order in Ts)

and the bounds follow: ``u+ > ||L_f phi||_1`` for ``J^+`` (eq. 22) and
``u+ > ||L_f phi||_1 / eig_min(J_s J_s^T)`` for ``J^T`` (eq. 13; with the printed ``K^-1`` of
eqs. 33/39 the ``K^2`` factors cancel). The bounds are sufficient conditions: a run may slide
with a smaller gain. Nothing here simulates; it reads recorded signals and evaluates ``J_s``
with the task model at a subsample of the recorded configurations.
"""

from __future__ import annotations

import numpy as np

__all__ = ["drift_from_samples", "gain_requirements"]


def drift_from_samples(phi: np.ndarray, ts: float, u_plus: float) -> np.ndarray:
    """``L_f phi`` at every sample but the last, from a J+ SMC run (see module docstring).

    Parameters
    ----------
    phi : ndarray (N, m)
        The recorded constraint ``phi`` (eq. 14's sliding variable), one row a sample.
    ts : float
        Sampling time ``Ts`` of the run (s).
    u_plus : float
        The run's fixed switching gain ``u+``.

    Returns
    -------
    ndarray (N - 1, m)
        ``(phi_{k+1} - phi_k) / Ts + sign(phi_k) u+``: the drift estimate, first order in
        ``Ts`` and exact only with the pseudoinverse law (``L_g phi u = -sign(phi) u+``).
    """
    return np.diff(phi, axis=0) / ts + np.sign(phi[:-1]) * u_plus


def gain_requirements(sig: dict, ts: float, u_plus: float, oracle, skip: float = 0.0,
                      every: int = 100) -> dict:
    """Largest ``||L_f phi||_1`` (eq. 22) and ``||L_f phi||_1 / eig_min(J J^T)`` (eq. 13) along
    the run, ignoring the first ``skip`` seconds (the reaching phase).

    Parameters
    ----------
    sig : dict
        The run's recorded signals as :func:`smcvs.study.runner.load_signals` gives them:
        ``t`` (N,), ``phi`` (N, m) and ``q`` (N, n) at least.
    ts : float
        Sampling time ``Ts`` of the run (s).
    u_plus : float
        The run's switching gain ``u+`` (with ``J_s^+``).
    oracle : TaskOracle
        The run's true task (:class:`smcvs.sim.oracle.TaskOracle`), to evaluate ``J_s`` at
        the recorded configurations against the desired pose at each time.
    skip : float
        Seconds ignored at the start (the reaching phase); default 0.
    every : int
        ``J_s J_s^T`` is evaluated at every ``every``-th kept sample only (it costs a
        Jacobian each); default 100.

    Returns
    -------
    dict
        ``pinv_bound`` (max ``||L_f phi||_1``, the eq. 22 bound), ``pinv_bound_median``,
        ``pinv_bound_met`` (fraction of kept samples where ``||L_f phi||_1 < u+``),
        ``transpose_bound`` (max ``||L_f phi||_1 / eig_min(J_s J_s^T)`` over the
        subsample, the eq. 13 bound) and ``eig_min_JJt`` (smallest eigenvalue met).
    """
    Lf = drift_from_samples(sig["phi"], ts, u_plus)
    t = sig["t"][:-1]
    keep = t >= skip
    l1 = np.abs(Lf[keep]).sum(axis=1)
    idx = np.flatnonzero(keep)[::every]
    eig = []
    for k in idx:
        J = oracle.task.jacobian(sig["q"][k], oracle.desired_pose(sig["t"][k]))
        eig.append(np.linalg.eigvalsh(J @ J.T)[0])
    eig = np.array(eig)
    l1_sub = np.abs(Lf[idx]).sum(axis=1)
    return {"pinv_bound": float(l1.max()), "pinv_bound_median": float(np.median(l1)),
            "pinv_bound_met": float(np.mean(l1 < u_plus)),
            "transpose_bound": float((l1_sub / eig).max()),
            "eig_min_JJt": float(eig.min())}


def claim_rows(members: list, scenarios: dict, oracles: dict, skip: float = 0.1) -> list:
    """Claims (:class:`smcvs.study.claims.Claim`): for each (scenario, order) J+ run, the gain
    bounds against the paper's u+ (Secs. 9.1 vi, 10.1 iv), over the ensemble.

    Parameters
    ----------
    members : list of dict
        One ``{(scenario, controller): signals}`` a member of the ensemble (member 0 the
        nominal run).
    scenarios, oracles : dict
        The scenario and its true task by scenario name.
    skip : float
        The reaching phase left out of the criterion (s).
    """
    from .claims import Claim, Number
    rows = []
    for key in members[0]:
        scn, ctrl = key
        sc = scenarios[scn]
        full = [gain_requirements(m[key], sc.ts, sc.u_plus_pinv, oracles[scn], skip=0.0)
                for m in members]
        late = [gain_requirements(m[key], sc.ts, sc.u_plus_pinv, oracles[scn], skip=skip)
                for m in members]
        rows.append(Claim(
            f"3.1-gain-bound-{scn}-{ctrl}", "3.1 eqs. 13, 22 / 7.3",
            f"Theorem 1: sliding is guaranteed when u+ > ||L_f phi||_1 (J+, eq. 22) or "
            f"u+ > ||L_f phi||_1 / eig_min(J J^T) (J^T, eq. 13); the paper tunes u+ empirically "
            f"(u+ = {sc.u_plus_pinv:g} with J+, {sc.u_plus_transpose:g} with J^T)",
            [Number(f"{scn} {ctrl}: max ||L_f phi||_1 after {skip:g} s",
                    [x["pinv_bound"] for x in late]),
             Number("max ||L_f phi||_1 over the run", [x["pinv_bound"] for x in full]),
             Number(f"median ||L_f phi||_1 after {skip:g} s",
                    [x["pinv_bound_median"] for x in late]),
             Number("fraction of the run meeting eq. 22", [x["pinv_bound_met"] for x in full],
                    "%", 100.0, ".1f"),
             Number(f"J^T bound (eq. 13) after {skip:g} s", [x["transpose_bound"] for x in late]),
             Number("eig_min(J J^T)", [x["eig_min_JJt"] for x in late])],
            f"each member: eq. 22 met by the J+ gain after the first {skip:g} s (max "
            f"||L_f phi||_1 < u+ = {sc.u_plus_pinv:g}, strictly)",
            [x["pinv_bound"] < sc.u_plus_pinv for x in late],
            "The bounds are sufficient, not necessary: the J^T runs slide with a gain below "
            f"their eq. 13 bound when it is exceeded. Ensemble of {len(members)} runs."))
    return rows

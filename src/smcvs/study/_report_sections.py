"""The report's tables: its sections, the parts and their figures, what is not yet covered.

Read by :mod:`smcvs.study.report` (which re-exports the public names).
"""

from __future__ import annotations

__all__ = ["SECTIONS", "PAPER_ORDER", "NOT_COVERED"]

#: The reproduction's parts in the paper's order: part name -> (title, stored-run folders).
SECTIONS = {
    "adaptive": ("Sec. 7.3 - switching-gain selection: adaptive gains (beyond the paper)",
                 ("runs/adaptive",)),
    "torque": ("Sec. 7.4 - adaptation to dynamic robot control (torque-level laws)",
               ("runs/torque",)),
    "simulation": ("Secs. 9-10.2 - simulated positioning and tracking tasks "
                   "(with the Sec. 3.1 gain bound and the Sec. 5.3 equivalence)",
                   ("runs/positioning", "runs/tracking")),
    "robustness": ("Sec. 10.3 - robustness against modelling errors and the sampling time",
                   ("robustness",)),
    "experiment": ("Sec. 11 - the experiments, on the digital twin (multi-rate, noisy vision)",
                   ("runs/experiment-positioning", "runs/experiment-tracking",
                    "runs/ibvs-positioning", "runs/eye-to-hand-positioning")),
    "beyond": ("Beyond the paper - higher-order sliding modes and derivative estimators "
               "(issue 16)", ()),
}

#: Statements of the paper that no claim of the reproduction judges, with why and where
#: else (if anywhere) they are checked. Each counts as "not yet covered".
NOT_COVERED = (
    ("3.2", "higher-order invariance: the sliding mode of the higher-order surface keeps the "
            "original constraint phi = 0",
     "a property of the surfaces, checked by the unit tests (tests/test_control.py), not a "
     "number of a run"),
    ("6.2 / 11.3", "the proposed SMC is smoother than earlier SMCs for VS because it yields "
                   "continuous joint velocities",
     "qualitative in the paper; the comparison laws of refs. [25-36] are not implemented"),
    ("6.4", "low computational cost",
     "measured by the benchmarks (python3 dev.py bench, benchmarks/results.json), not by "
     "the reproduction"),
    ("11.1 ii", "the server thread runs at 4 ms as the robot requires",
     "needs a real KUKA controller; the RSI link is tested against an emulator and its "
     "timing by benchmarks/bench_rsi.py (issue 5: this machine's scheduler stalls)"),
    ("11.2-11.3", "the numbers of the real robot, camera and marker screen (Figs. 14-18)",
     "reproduced on the digital twin of Sec. 11 only; no camera or robot is attached here"),
)

#: Which part owns a figure, by file-name pattern (figures of no part go to "other").
_FIGURE_OWNER = (
    (r"fig(0[2-9])_|tracking_error_norm", "simulation"),
    (r"fig1[0-2]_", "robustness"),
    (r"fig1[3-8]_|ibvs_|eye_to_hand_", "experiment"),
    (r"torque_", "torque"),
    (r"adaptive_", "adaptive"),
    (r"beyond_", "beyond"),
)

#: verdict -> (label, CSS class)
_VERDICT = {"holds": ("holds", "holds"), "does not": ("does not", "fails"),
            "mixed": ("mixed", "mixed"), "reported": ("reported", "reported")}

#: The report's sections in the paper's order: (anchor, title, claim-id test); the first
#: section whose test accepts a claim shows it. The parts beyond the paper come last.
PAPER_ORDER = (
    ("sec-6.1", "Sec. 6.1 - IBVS features (on the digital twin)",
     lambda cid: cid.startswith("6.1-")),
    ("sec-7.3", "Sec. 7.3 - switching-gain selection (Theorem 1, eqs. 13 and 22)",
     lambda cid: cid.startswith("3.1-")),
    ("sec-7.4", "Sec. 7.4 - adaptation to dynamic robot control (torque-level laws)",
     lambda cid: cid.startswith("torque-") and cid != "torque-eq53-adaptive"),
    ("sec-8", "Sec. 8 - eye-to-hand configuration (on the digital twin)",
     lambda cid: cid.startswith("8-")),
    ("sec-9", "Sec. 9 - simulated positioning task", lambda cid: cid.startswith("9.")),
    ("sec-10.1", "Sec. 10.1 - conditions of the simulated tracking task",
     lambda cid: cid.startswith("10.1-")),
    ("sec-10.2", "Sec. 10.2 - simulated tracking task", lambda cid: cid.startswith("10.2-")),
    ("sec-10.3", "Sec. 10.3 - robustness against modelling errors and the sampling time",
     lambda cid: cid.startswith("10.3-")),
    ("sec-11", "Sec. 11 - the experiments, on the digital twin (multi-rate, noisy vision)",
     lambda cid: cid.startswith("11.")),
    ("beyond-hosm", "Beyond the paper - higher-order sliding modes and derivative estimators "
     "(issue 16)", lambda cid: cid.startswith("beyond-")),
    ("beyond", "Beyond the paper - adaptive switching gains (Sec. 7.3's further work)",
     lambda cid: True),
)

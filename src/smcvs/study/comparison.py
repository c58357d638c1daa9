"""The six controllers of the paper's comparison (Figs. 3-12), shared by the study modules."""

__all__ = ["COMPARISON"]

#: The six controllers of Figs. 3-12: the SMCs using accelerations (eq. 34) and jerks (eq. 40)
#: with J_s^+ and J_s^T, and their continuous equivalents (eqs. 43, 46).
COMPARISON = ("smc-acc-pinv", "smc-acc-transpose", "continuous-vel",
              "smc-jerk-pinv", "smc-jerk-transpose", "continuous-acc")

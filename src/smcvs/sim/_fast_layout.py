"""The layout of the fast path's model and workspace: flag, parameter and slot indices.

As in Pinocchio, the immutable model (DH table ``DH``, flags ``ip``, parameters ``fp``, and the
model's matrices and vectors, copied into reserved slots) is kept apart from the workspace. The
workspace is four arrays of named slots, ``M4`` (4x4), ``M6`` (6x6), ``M3`` (3x3) and ``V``
(vectors of 6); kernels address slots by index (``M4[M4_FE, i, j]``) rather than by views,
because every view costs a reference count (about 10 ns) and a step makes hundreds of them.
For the same reason the kernels of the step allocate nothing and are compiled without Numba's
reference counting (``_nrt=False``): otherwise each array argument of each call costs an
atomic increment and decrement (some 80 a step, a third of its time, measured on this machine).
Numba freezes these module constants into the compiled kernels.
"""

#: ip, int64 flags
I_ORDER, I_FAMILY, I_INVERSE, I_SURFACE, I_SECOND, I_TARGET, I_ESTIMATE, I_ANY_MODEL, \
    I_JOINT_ERR, I_JAC_ERR, I_TM_ERR, I_LOWLEVEL, I_SPEED, I_PINV_METHOD, I_DH_ERR, \
    I_CVE_UR0, I_CVEB_UR0, I_ADAPT = range(18)
#: ... and how the second-order terms (``J_s' q'``, eq. 4, and the target partials) are
#: computed: the reference's central differences or closed forms (smcvs.sim._fast_rates)
I_DERIV = 18
N_IP = 19
#: fp, float64 parameters
F_TS, F_UPLUS, F_K1, F_K2, F_LG, F_RCOND, F_HT, F_HJ, F_MINSIG, F_TWO = range(10)
#: ... and the adaptive gain's (smcvs.sim._fast_adaptive): K_bar, c of eps = c u+ Ts, a fixed
#: eps (NaN: none), u_min, u_max, mu (Plestan's floor), the gain's value at the start
F_RATE, F_BANDF, F_EPS, F_UMIN, F_UMAX, F_MU, F_U0 = range(10, 17)
#: ... and the higher-order laws' (smcvs.sim._fast_hosm): k1, k2 of eqs. H1, H3 (alpha, beta
#: of eq. H2), the law's own period ts (of v' = -k2 sign(phi)), the STA's v at the start (6
#: slots), and eq. H3's ``h^2 k1^2`` and ``h^2 k2`` (as Python rounds them; for eq. H2 the
#: second slot holds its regularization ``eps``)
F_HG1, F_HG2, F_HTS, F_V0 = range(17, 21)
F_HK1SQ, F_HBAND = 26, 27
N_FP = 28
#: DH, shape (2, 6, 5): [true robot, controller's robot] x joint x [d, a, offset, cos, sin alpha]
DH_TRUE, DH_MODEL = 0, 1

VEL, ACC, JERK = 0, 1, 2
SMC, CONTINUOUS, STA, QC2, ISTA = 0, 1, 2, 3, 4
PINV, TRANSPOSE = 0, 1
STATIC, ELLIPSOIDAL = 0, 1
ADAPT_NONE, ADAPT_PLESTAN, ADAPT_HUANG = 0, 1, 2
DIFFERENCE, ANALYTIC = 0, 1
ST_OK, ST_NONFINITE_STATE, ST_SPEED, ST_SINGULAR_CONFIG, ST_SINGULAR, ST_NONFINITE_CMD = range(6)

# --- 4x4 slots: frames F_M_0..F_M_6 (0..6), the model's transforms, scratch
M4_BASE, M4_TOOL, M4_EMC, M4_FMCS0, M4_OMCS = 7, 8, 9, 10, 11
N_MODEL_M4 = 5                      # model mats (base, tool, eMc, static F_M_C*, oMcs) -> 7..11
M4_A, M4_FE, M4_FMC, M4_CSMC, M4_FMCS, M4_FMCS_P, M4_FMCS_M, M4_INV, M4_INV_P, M4_INV_M, \
    M4_POSE, M4_FMC_H = range(12, 24)
N_M4 = 24
# --- 6x6 slots: the model's (true cVe, controller's cVe, j_e P), then scratch
M6_CVE, M6_CVE_B, M6_JEPP = 0, 1, 2
N_MODEL_M6 = 3
M6_L, M6_LT, M6_LC, M6_EJE, M6_EJE_H, M6_J0, M6_J, M6_JP, M6_JM, M6_D, M6_JB, M6_JINV, \
    M6_SVW, M6_SVV, M6_JPREV, M6_LU = range(3, 19)
M6_EJED = 19                        # eJe' (smcvs.sim._fast_rates, with a Jacobian error)
N_M6 = 20
# --- 3x3 scratch
M3_RX, M3_RY, M3_RZ, M3_RXY, M3_S, M3_SS, M3_B = range(7)
M3_CSR, M3_CSRB = 7, 8              # c*R_c of the truth at q and of the belief at q_hat
N_M3 = 9
# --- vectors: the model's (initial state, speed stop, error patterns), then scratch
V_Q0, V_QD0, V_QDD0, V_QDSTOP, V_QEP, V_TMP, V_CEP, V_CGP = range(8)
N_MODEL_V = 8
V_Q, V_QD, V_QDD, V_S, V_SP, V_SM, V_EDOT, V_EDDOT, V_DEDT, V_DDEDT, V_JDQ, V_QH, V_QP, V_QM, \
    V_PHI, V_SGN, V_U, V_UA, V_T1, V_T2, V_X, V_JDQB, V_DEDTB, V_DDEDTB, V_SIG, V_PIV, \
    V_CHECK, V_ADAPT, V_STA, V_W, V_HCALLS = range(8, 39)
# the closed-form second-order terms (smcvs.sim._fast_rates): body twists [v; w] of the tool
# (eJe q') and their rates at q'' = 0 (eJe' q') of the true chain at q (oracle), at q_hat and of
# the controller's chain (belief); the belief's feature at q_hat; the camera's twist and rate;
# the desired camera frame's twist and rate
V_NU, V_NUD, V_NUB, V_NUDB, V_NUM, V_NUDM, V_SH, V_XI, V_XID, V_TW, V_TWD = range(39, 50)
N_V = 50
# V_CHECK holds the singularity-check state: [valid, sigma_lo, sigma_hi of the last exact SVD,
# exact SVDs, and bounds lo, hi on the singular values of this step's J (for apply_inverse)]
# V_ADAPT the adaptive gain's: [u+ of the next step, u+ used, sigma, eps, 0, 0]
# V_STA the super-twisting integral v (eqs. H1, H3), V_W the higher-order law's w (eqs. H1, H2),
# V_HCALLS [number of calls of the higher-order law, 0, 0, 0, 0, 0]

# --- record columns (one row per sample t_k)
R_Q, R_QD, R_QDD, R_CAM, R_TGT, R_E, R_EDOT, R_PHI, R_CMD = 0, 6, 12, 18, 24, 27, 33, 39, 45
R_UPLUS, R_EPS = 51, 52             # the switching gain used and the adaptive band (NaN: fixed)
N_REC = 53
#: length of the per-run output: final q, q', q'', the true and believed J_s, counters, and
#: the adaptive gain's next value (``out[92]``), the super-twisting ``v`` (``out[93:99]``) and
#: the number of calls of a higher-order law (``out[99]``)
N_OUT = 18 + 72 + 3 + 7

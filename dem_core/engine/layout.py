"""The indices and sizes the kernel's arrays share (:mod:`dem_core.engine.integrator`,
:mod:`dem_core.engine.forces`, the bundles of :mod:`dem_core.engine.kernel`): the return codes,
the ledger, stats and driven-log slots, the columns of the per-pair and per-wall constants and
the per-strip partial sums. Plain module constants: Numba reads them as compile-time values."""

from __future__ import annotations

import numpy as np

# Return codes of `advance`.
OK = 0
NEED_CAPACITY = 1
NONFINITE = 2
PAIR_OVERLAP = 3
WALL_OVERLAP = 4

# Ledger slots (cumulative, J).
DRIVE_WORK = 0
BASAL = 1
NORMAL_DAMPING = 2
TANGENTIAL_DAMPING = 3
COULOMB_SLIP = 4
LEDGER_SIZE = 5

# Stats slots: counts of the last step, except N_REBUILDS (cumulative).
N_CONTACTS = 0
N_SLIDING = 1
N_REBUILDS = 2
N_HELD = 3
STATS_SIZE = 4

# Driven-body log (``Workspace.driven_log``, float64, cumulative until reset): what a run of the
# intruder needs at every step and 2 ms samples would miss (a breakout lasting a few steps).
DL_STEPS = 0  # steps counted
DL_HELD_STEPS = 1  # steps on which the driven body was held (or stopped) by basal friction
DL_FIRST_FAST = 2  # 1 + the step index of the first step ending above v' (0: none yet)
DL_MAX_SPEED = 3  # largest speed at the end of a step, m/s
DRIVEN_LOG_SIZE = 4


# Per listed pair, the factors of its contact law that stay fixed while the two bodies touch
# (``pair_const[k, PC_*]``), computed at every list rebuild by :func:`pair_constants`.
PC_R_SUM = 0  # r_i + r_j
PC_BOUND = 1  # overlap bound, max_overlap_ratio x min(r_i, r_j)
PC_X_SCALE = 2  # contact_scales(...)
PC_K_SCALE = 3
PC_KT_RATIO = 4
PC_DAMP_N = 5
PC_DAMP_T = 6
PC_MU = 7
PAIR_CONST_SIZE = 8  # one 64-byte cache line per pair

# Per wall candidate q (body near_wall[q]), the factors of its wall contacts that stay fixed
# (``wall_const[q, WC_*]``), computed with the pair constants by :func:`wall_constants`.
WC_X_SCALE = 0  # wall_scales(...)
WC_K_SCALE = 1
WC_KT_RATIO = 2
WC_DAMP_N = 3
WC_DAMP_T = 4
WC_MU = 5
WC_BOUND = 6  # overlap bound, max_overlap_ratio x r_i
WALL_CONST_SIZE = 8

# Per-strip partial sums (one row per strip, padded to 128 bytes so strips do not share a cache
# line): the ledger slots, then the contact, sliding and held counts and the rebuild flag.
P_CONTACTS = 5
P_SLIDING = 6
P_HELD = 7
P_REBUILD = 8
PART_SIZE = 16

# A crossing pair's share for its partner (``share[m]``): fx, fy, tz, then the five viscous terms.
SHARE_SIZE = 8

# Hot loops index with unsigned integers: Numba then skips the negative-index (wraparound) fix-up
# it adds to every access with a signed index, which LLVM cannot drop when a loop starts at a
# value loaded from memory (~12% of the step on the paper system).
ONE = np.uint64(1)

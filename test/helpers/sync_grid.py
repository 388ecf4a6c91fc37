# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Measured winch angles on the drives' SYNC grid: each state's SYNC number from its stamp."""

import numpy as np


def sync_numbers(t, period):
    """SYNC number of each state stamped ``t`` (s), counted from the first, ``period`` apart."""
    return np.round((np.asarray(t) - t[0]) / period).astype(int)


def grid_accelerations(t, q, period):
    """Second differences of the angles q (n, 3) on the SYNC grid (rad/s^2).

    Only three consecutive SYNCs make one: a state the client missed leaves a hole, not a
    longer step.
    """
    k = sync_numbers(t, period)
    triple = (np.diff(k)[1:] == 1) & (np.diff(k)[:-1] == 1)
    return (np.diff(q, 2, axis=0) / period ** 2)[triple]

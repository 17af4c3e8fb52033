"""The plan's dense figures (``verify._dense``: the interpolant's samples for eq. 25, the
clearance and the energy audit) reconstruct every sample in one mapped call: the same
numbers as one call of the model's ``reconstruct`` per sample, to the bit (the mapped
function runs the same expressions column by column)."""

from __future__ import annotations

import design_support
import numpy as np

from uvg_ros.optim.verify import PER_INTERVAL, _dense

design, model, reference = (design_support.design, design_support.model,
                            design_support.reference)


def test_mapped_dense_samples_equal_one_call_per_sample(model, reference):
    times, q, dq, tau = _dense(model, reference, PER_INTERVAL)
    assert len(times) == reference.N * PER_INTERVAL + 1
    for i in (0, 1, len(times) // 3, len(times) - 1):
        z, u = reference.interp(times[i])
        q_i, dq_i = (np.asarray(v).ravel() for v in model.reconstruct[1](z))
        assert np.array_equal(q[i], q_i) and np.array_equal(dq[i], dq_i)
        assert np.array_equal(tau[i], u)

"""Robot trajectories from an AL-DMP: a quintic time schedule (at rest at both ends)
sampled at a controller step, with velocities and accelerations (the paper's eqs 39-41).

``sample(aldmp, duration=2.0, dt=0.01)`` or ``sample(aldmp, limits=(max_speed,
max_acceleration))`` returns a dict of arrays ``t``, ``s``, ``position``, ``velocity``,
``acceleration`` in the primitive's units (image pixels for a prediction).

``write(segments, limits=...)`` is what ``cargo xtask predict --trajectory`` writes: a
prediction's segments each on its own quintic (at rest at every corner) on a writing plane in
metres, with ``pen_down``.
"""

from ._native import sample, shortest_duration, write

__all__ = ["sample", "shortest_duration", "write"]

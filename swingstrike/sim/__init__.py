"""The simulated stand: pendulum physics, impacts, target and trial draws (pure logic)."""

#: An output of the simulated world (a field, an arm state, a truth message) sent this much
#: after its due instant (s) is late: the stand says so loudly and counts it. A real
#: stand's outputs are never late. The world's physics does not depend on it (it is computed
#: ahead, and setpoints take effect at their sender's stamp plus the command latency), so a
#: late delivery is like a late camera transport, not a different world.
WORLD_LATE_S = 0.005

#: A trial is void (never a success) if its world delivered an output later than this (s):
#: a whole field period at 25 fields/s, beyond which the pipeline saw a camera slower than
#: the stand's, or if a setpoint reached the world after its moment (``setpoints_late``).
WORLD_VOID_S = 0.040

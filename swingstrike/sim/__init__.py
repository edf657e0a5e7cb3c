"""The simulated stand: pendulum physics, impacts, target and trial draws (pure logic)."""

#: An output of the simulated world (a field, an arm state, a truth message) sent this much
#: after its due instant (s) means the world has fallen behind real time: the stand says so
#: loudly and the experiment voids the trial. A real stand's physics is never late.
WORLD_LATE_S = 0.005

"""Every zenoh key of the bus, in one place (MCAP topics are the same strings)."""

from __future__ import annotations

PREFIX = "ss"

FRAMES = f"{PREFIX}/camera/{{camera}}/frames"      # swingstrike.Frame (shared memory)
OBSERVATIONS = f"{PREFIX}/tracker/observations"     # swingstrike.BallObservations
ANNOTATIONS = f"{PREFIX}/camera/{{camera}}/annotations"  # foxglove.ImageAnnotations
MOTION = f"{PREFIX}/estimator/motion"               # swingstrike.MotionEstimate
PLAN = f"{PREFIX}/planner/plan"                     # swingstrike.StrikePlan
SETPOINT = f"{PREFIX}/arm/setpoint"                 # swingstrike.ArmSetpoint
ARM_STATE = f"{PREFIX}/arm/state"                   # swingstrike.ArmState
SEQUENCER = f"{PREFIX}/sequencer/state"             # swingstrike.SequencerState
COMMAND = f"{PREFIX}/experiment/command"            # swingstrike.ExperimentCommand
OUTCOME = f"{PREFIX}/experiment/outcome"            # swingstrike.ExperimentOutcome
HEARTBEAT = f"{PREFIX}/heartbeat/{{process}}"       # swingstrike.Heartbeat
LOG = f"{PREFIX}/log/{{process}}"                   # swingstrike.LogLine
ALIVE = f"{PREFIX}/alive/{{process}}"               # liveliness tokens
SIM_CAMERA = f"{PREFIX}/sim/camera/{{camera}}"      # swingstrike.Frame: the sim stand's "camera cable"
TRUTH = f"{PREFIX}/sim/truth"                       # swingstrike.SimTruth: evaluation only
ALL = f"{PREFIX}/**"

# Keys no pipeline process may subscribe to: the simulator's ground truth.
EVALUATION_ONLY = (TRUTH,)

# Keys whose samples move the arm or drive the experiment: the sequencer's setpoints, the
# arm driver's state (the sequencer and planner act on it), the planner's strike plans and
# the experiment's commands. `swingstrike replay` never republishes them unless they are
# named one by one, and not at all while an arm driver is alive (swingstrike.tools.replay).
ACTUATOR_TOPICS = (SETPOINT, ARM_STATE, PLAN, COMMAND)
# Processes that drive the arm (the simulated stand plays the arm driver): their heartbeat
# or liveliness token on the bus means a live arm.
ARM_DRIVER_PROCESSES = ("sim_stand",)


def is_evaluation_only(key: str) -> bool:
    """True when a key (or key expression) could deliver the simulator's truth."""
    if key.endswith("/**"):
        return any(t.startswith(key[:-2]) for t in EVALUATION_ONLY)
    return key in EVALUATION_ONLY or key == f"{PREFIX}/sim/*"

BACKGROUND = f"{PREFIX}/camera/{{camera}}/background"  # queryable: swingstrike.Frame

#: The depth of a live camera stream's keep="latest" inbox (Node.subscribe's ``depth``): the
#: grabber's camera cable and the tracker's frames keep their two newest fields, so a field
#: is dropped only when two newer ones wait. A hiccup of the loop shorter than one field
#: period (2 ms at 500 fields/s) then costs no field, at most one field period of latency.
FIELDS_KEPT = 2

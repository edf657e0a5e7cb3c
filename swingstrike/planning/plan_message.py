"""A checked Plan as the StrikePlan bus message (what procs/planner.py publishes)."""

from __future__ import annotations

from typing import Any

from swingstrike.msgs import StrikePlan
from swingstrike.planning.plan import Plan
from swingstrike.wire import OPERATION_CODES


def _vec(out: Any, v: Any) -> None:
    out.x, out.y, out.z = (float(c) for c in v)


def plan_msg(plan: Plan, t_ns: int, committed: bool, planning_us: float, trial: int) -> StrikePlan:
    """The bus message of a feasible plan (``t_ns``: the estimate's time; ``planning_us``:
    how long planning took), with the joint path of its strike line when the plan carries
    one (a committed plan: :meth:`StrikePlanner.commit`), as samples x 6 rows."""
    msg = StrikePlan(t_ns=t_ns, plan_id=plan.plan_id, operation=OPERATION_CODES[plan.operation],
                     feasible=True, committed=committed, strike_time_s=plan.t_s,
                     tau_s=plan.tau_s, racket_speed_m_s=plan.racket_speed_m_s,
                     tau1_s=plan.tau1_s, slack_s=plan.slack_s,
                     root_index=max(0, int(plan.root_index)), planning_us=planning_us,
                     commit_time_s=plan.commit_time_s, collision_time_s=plan.t_collision_s,
                     root_group=plan.root_group, expected_miss_m=float(plan.errors.miss_m),
                     trial=trial)
    _vec(msg.impact_point, plan.impact_point_m)
    _vec(msg.racket_normal, plan.normal)
    _vec(msg.p0, plan.p0_m)
    _vec(msg.p1, plan.p1_m)
    _vec(msg.contact_point, plan.contact_point_m)
    msg.q_p0.extend(map(float, plan.q_p0))
    msg.q_impact.extend(map(float, plan.q_impact))
    msg.q_p1.extend(map(float, plan.q_p1))
    if plan.path is not None:
        msg.path_s_m.extend(plan.path.s_m.tolist())
        msg.path_q_rad.extend(plan.path.q_samples.reshape(-1).tolist())
    return msg

"""The strike planner (paper sections 5, 6): motion models in, a checked plan or a refusal out.

This module is the orchestration: the roots of the operation's equation, earliest first,
each aimed (aiming), checked for robustness (outcome), the arm's reach, kinematics, time
budget and the plate's clearance (clearance), and the first that passes made a Plan (plan);
failures re-planning must not redo are remembered (memory).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import replace

import numpy as np

from swingstrike.arm.puma560 import IkFailure, Puma560
from swingstrike.arm.strike_line import strike_path
from swingstrike.estimation.model import MotionModel, position_sigma_at
from swingstrike.planning.aiming import aim
from swingstrike.planning.clearance import PlateClearance
from swingstrike.planning.config import PlannerConfig
from swingstrike.planning.geometry import StandGeometry, bisector_plane
from swingstrike.planning.inputs import check_inputs
from swingstrike.planning.kinematics import StrokeConfigurations, StrokeKinematics
from swingstrike.planning.memory import FailureMemory
from swingstrike.planning.outcome import Misses, OutcomePredictor
from swingstrike.planning.plan import Candidate, Fragile, Plan, make_plan
from swingstrike.planning.ball_roots import ball_roots, bisector_roots
from swingstrike.planning.combo_roots import combo_roots
from swingstrike.planning.strike_time import Root, TauTable
from swingstrike.planning.target_roots import target_roots
from swingstrike.planning.timing import ArmTiming, reach_radius_m
from swingstrike.refusal import Refusal, RefusalReason


class StrikePlanner:
    """Plans strikes for the operations "target", "ball" and "combo" (pure logic, no I/O).

    ``plan(models, operation, t_now_s, q_current)`` returns a :class:`Plan` for the earliest
    feasible root or a :class:`Refusal`; call it again whenever the estimate improves. The
    instance remembers the last plan: a re-plan that keeps the same root keeps its plan id
    and warm-starts the inverse kinematics from it; once ``t_now`` passes the plan's
    :meth:`commit_time_s` the same plan is returned unchanged until its t_s (then it is
    forgotten). :meth:`commit` gives the committed plan its strike line's joint path (for
    the sequencer). :meth:`reset` forgets it at once (new trial).
    """

    def __init__(self, config: PlannerConfig, arm: Puma560, stand: StandGeometry) -> None:
        self.config = config
        self.arm = arm
        self.stand = stand
        self.timing = ArmTiming(arm, config.trajectory)
        self.kinematics = StrokeKinematics(arm)
        self.outcome = OutcomePredictor(stand, config.impact)
        self.clearance = PlateClearance(arm, stand.balls, self.timing.hold_s,
                                        config.half_stroke_m)
        #: failures of earlier calls of this trial (see :class:`FailureMemory`)
        self.memory = FailureMemory()
        self._shoulder = arm.base_to_stand_point(np.zeros(3))
        self._reach = reach_radius_m(arm)
        self._last: Plan | None = None
        self._next_id = 1

    # ------------------------------------------------------------------ public
    def reset(self) -> None:
        """Forget the last plan and the remembered failures (a new trial)."""
        self._last = None
        self.memory.reset()

    def withdraw(self, plan: Plan, why: str) -> None:
        """Drop ``plan`` (its root is remembered as too late, so re-planning moves on to the
        next one): for a caller that finds, on its own clock, that the plan can no longer be
        executed in time."""
        if self._last is plan:
            self._last = None
        self.memory.remember_kinematic(plan.operation, plan.t_s, plan.contact_point_m,
                                       Refusal(RefusalReason.TOO_LATE, why))

    def commit_time_s(self, plan: Plan) -> float:
        """The time after which ``plan`` must not change: the arm must leave for P0 then,
        t_s - tau1 - margin (tau1 includes the command lead)."""
        return plan.t_s - plan.tau1_s - self.config.margin_s

    def commit(self, plan: Plan) -> Plan:
        """``plan``, committed (past :meth:`commit_time_s`), with the joint path of its
        strike line: walked once here from its q_p0 exactly as the sequencer's
        ``plan_strike_motion`` would walk it (``strike_path``, the trajectory settings of
        the config), so that the sequencer's real-time process does not; without one when
        the walk is refused (the sequencer then walks and refuses it the same way). Later
        calls of :meth:`plan` return the plan with its path."""
        path = strike_path(self.arm, self.config.trajectory, plan.q_p0, plan.q_impact,
                           plan.q_p1)
        committed = replace(plan, path=None if isinstance(path, Refusal) else path)
        if self._last is plan:
            self._last = committed
        return committed

    def plan(self, models: Sequence[MotionModel | None], operation: str, t_now_s: float,
             q_current: np.ndarray) -> Plan | Refusal:
        """The plan for the earliest feasible root of ``operation``, or why there is none.

        ``models``: [ball 1, ball 2] (ball 2 unused by "target"); ``t_now_s``: the time the
        plan is made for (s, the models' clock); ``q_current``: the arm's joint angles (rad),
        assumed at rest. Never raises for bad input: it becomes a Refusal.
        """
        try:
            return self._plan(models, operation, t_now_s, q_current)
        except (ValueError, ArithmeticError, TypeError, IndexError) as exc:   # never raise:
            # bad input that slipped past the checks (e.g. a nonlinear model whose params
            # leave its sphere, found only when it is integrated) becomes a refusal
            return Refusal(RefusalReason.INVALID_INPUT, f"planning failed: {exc}")

    # ------------------------------------------------------------------ planning
    def _plan(self, models: Sequence[MotionModel | None], operation: str, t_now_s: float,
              q_current: np.ndarray) -> Plan | Refusal:
        checked = check_inputs(models, operation, t_now_s, q_current, self.arm, self.stand,
                               self.config)
        if isinstance(checked, Refusal):
            return checked
        used, q_now = checked.models, checked.q
        last = self._last
        if last is not None:
            if t_now_s >= last.t_s or last.operation != operation:
                self._last = last = None
            elif t_now_s >= self.commit_time_s(last):
                return last
        self.memory.keep_only(operation)
        cfg = self.config
        t_lo = t_now_s + self.timing.lead_s + self.timing.hold_s
        t_hi = min(t_now_s + cfg.horizon_s,
                   min(m.last_time_s for m in used) + cfg.max_prediction_s)
        failures: list[tuple[float, Refusal]] = []   # (t_s, why) of each root tried
        fragile: list[tuple[int, Root]] = []   # (table, root) that would miss at a corner
        robust = operation in cfg.robust_operations
        tables = [cfg.tau_table]
        if operation != "target":
            tables.extend(cfg.fallback_tau_tables)
        for k, table in enumerate(tables):
            for n_seen, root in enumerate(self._roots(operation, used, t_lo, t_hi, table)):
                if n_seen >= cfg.max_candidates:
                    break
                out = self._try_root(root, operation, used, t_now_s, q_now, robust, k)
                if isinstance(out, Plan):
                    self._last = out
                    return out
                if isinstance(out, Fragile):
                    fragile.append((k, root))
                    continue
                failures.append((root.t_s, out))
        # no robust root: the earliest fragile one that is feasible (a strike that may
        # miss beats none; a later fragile one is not better enough to wait for)
        for k, root in fragile:
            out = self._try_root(root, operation, used, t_now_s, q_now, False, k)
            if isinstance(out, Plan):
                self._last = out
                return out
            assert isinstance(out, Refusal)   # not robust-checked: never Fragile
            failures.append((root.t_s, out))
        failures.sort(key=lambda f: f[0])
        cands = tuple((t, f"{r.reason.value}: {r.detail}") for t, r in failures)
        if not failures:
            return Refusal(RefusalReason.NO_ROOT,
                           f"no root of the {operation!r} equation in the accepted groups "
                           f"within [{t_lo - t_now_s:.2f}, {t_hi - t_now_s:.2f}] s", cands)
        t_chosen, chosen = next((f for f in failures if f[1].reason != RefusalReason.TOO_LATE),
                                failures[0])
        return Refusal(chosen.reason, f"t_s = +{t_chosen - t_now_s:.3f} s: {chosen.detail} "
                                      f"({len(failures)} root(s) tried)", cands)

    def _roots(self, operation: str, used: list[MotionModel], t_lo: float,
               t_hi: float, tau_table: TauTable) -> Iterator[Root]:
        cfg = self.config
        st = cfg.strike_time
        m1 = used[0]
        if operation == "target":
            tgt = self.stand.targets_m["target"]
            for r in target_roots(m1, (tgt[0], tgt[1]), t_lo, t_hi, st):
                if r.group in cfg.target_groups:
                    yield r
            return
        m2 = used[1]
        if operation == "ball":
            if cfg.ball_aiming == "bisector":
                plane = bisector_plane((m1.rest_x_m, m1.rest_y_m), (m2.rest_x_m, m2.rest_y_m))
                gen = bisector_roots(m1, m2, plane, self.stand.balls[1].radius_m, t_lo, t_hi,
                                     tau_table, st)
            else:
                gen = ball_roots(m1, m2, t_lo, t_hi, tau_table, st)
            for r in gen:
                if r.group in cfg.ball_groups:
                    yield r
            return
        tgt = self.stand.targets_m["combo"]
        for r in combo_roots(m1, m2, (tgt[0], tgt[1]), t_lo, t_hi, tau_table, st):
            if r.group in cfg.combo_groups:
                yield r

    def _try_root(self, root: Root, operation: str, used: list[MotionModel], t_now_s: float,
                  q_now: np.ndarray, robust: bool = False, table: int = 0
                  ) -> Plan | Refusal | Fragile:
        """Check one root (``table``: which tau table it came from); a failure that newer
        estimates will not cure is remembered for the rest of the trial, so that re-planning
        at the estimator's rate does not redo it (see :class:`FailureMemory`)."""
        known = self.memory.sticky(operation, table, root.t_s, robust)
        if known is not None:
            return known
        out = self._check_root(root, operation, used, t_now_s, q_now, robust)
        if not isinstance(out, Plan):
            self.memory.remember_if_sticky(operation, table, root.t_s, out)
        return out

    def _check_root(self, root: Root, operation: str, used: list[MotionModel], t_now_s: float,
                    q_now: np.ndarray, robust: bool) -> Plan | Refusal | Fragile:
        cfg = self.config
        m1 = used[0]
        m2 = used[1] if len(used) > 1 else None
        sigma1 = position_sigma_at(m1, root.t_s)
        sigma2 = position_sigma_at(m2, root.t_collision_s) if m2 is not None else math.nan
        worst = max(sigma1, sigma2 if m2 is not None else 0.0)
        if not worst <= cfg.max_sigma_m:
            return Refusal(RefusalReason.UNCERTAIN, f"sigma {worst * 1e3:.1f} mm at t_s > "
                                                    f"{cfg.max_sigma_m * 1e3:.1f} mm")
        cand = aim(root, operation, m1, m2, self.stand, cfg)
        if isinstance(cand, Refusal):
            return cand
        misses: Misses | None = None
        if robust:
            misses = self.outcome.misses(operation, root, cand, m1, m2)
            spread = max(misses.misses_m)
            if not spread <= -cfg.robust_margin_m:
                return Fragile(f"misses by {spread * 1e3:+.1f} mm at a corner of the "
                               f"impact scatter")
            if operation == "combo":
                assert m2 is not None
                t_miss = self.outcome.combo_target_miss(m1, m2, misses)
                if not t_miss <= -cfg.robust_margin_m:
                    return Fragile(f"ball 2 would miss the target by {t_miss * 1e3:+.1f} mm")
        if cand.speed_m_s > cfg.racket_speed_max_m_s:
            return Refusal(RefusalReason.TOO_FAST, f"racket speed {cand.speed_m_s:.3f} m/s > "
                                                   f"{cfg.racket_speed_max_m_s:.3f} m/s")
        if float(np.linalg.norm(cand.contact_m - self._shoulder)) > self._reach or float(
                np.linalg.norm(cand.p0_m - self._shoulder)) > self._reach:
            return Refusal(RefusalReason.UNREACHABLE,
                           "the strike point is beyond the arm's reach")
        # the racket cannot be faster than V on the run-up: tau3 >= L / V
        tau1_lo = self.timing.lead_s + self.timing.hold_s + cfg.half_stroke_m / cand.speed_m_s
        if root.t_s - t_now_s <= tau1_lo + cfg.margin_s:
            return Refusal(RefusalReason.TOO_LATE, f"t_s - t_now = {root.t_s - t_now_s:.3f} s "
                                                   f"< lower bound of tau1 + margin "
                                                   f"{tau1_lo + cfg.margin_s:.3f} s")
        known = self.memory.kinematic(operation, root.t_s, cand.contact_m, cfg.root_match_tol_s)
        if known is not None:
            return known
        qs = self._configurations(cand, q_now)
        if isinstance(qs, Refusal):
            self.memory.remember_kinematic(operation, root.t_s, cand.contact_m, qs)
            return qs
        approach = self.timing.approach_s(q_now, qs.q_p0)
        if approach is None:
            return Refusal(RefusalReason.JOINT_LIMIT, "no joint move from q_current to P0")
        run = self.timing.run_up(qs.q_p0, qs.q_impact, qs.q_p1, cfg.half_stroke_m,
                                 cand.speed_m_s)
        if isinstance(run, str):
            return Refusal(RefusalReason.TOO_FAST, run)
        tau1 = self.timing.lead_s + approach + self.timing.hold_s + run.tau3_s
        slack = root.t_s - t_now_s - tau1 - cfg.margin_s
        if not slack > 0.0:
            self.memory.remember_kinematic(
                operation, root.t_s, cand.contact_m,
                Refusal(RefusalReason.TOO_LATE,
                        f"t_s - t_now < tau1 + margin = {tau1 + cfg.margin_s:.3f} s"))
            return Refusal(RefusalReason.TOO_LATE,
                           f"t_s - t_now = {root.t_s - t_now_s:.3f} s < tau1 + margin = "
                           f"{tau1 + cfg.margin_s:.3f} s (lead {self.timing.lead_s:.3f}, "
                           f"approach {approach:.3f}, hold {self.timing.hold_s:.3f}, run-up "
                           f"{run.tau3_s:.3f})")
        clearance = self.clearance.strike_gap_m(m1, m2, cand, root.t_s, root.t_collision_s,
                                                run)
        t_arrive = root.t_s - run.tau3_s - self.timing.hold_s
        approach_gap = self.clearance.approach_gap_m(m1, m2, q_now, qs.q_p0,
                                                     t_arrive - approach, t_arrive)
        if approach_gap < cfg.racket_clearance_m + 0.01:
            return Refusal(RefusalReason.RACKET_IN_PATH,
                           f"on its way to P0 the plate comes within {approach_gap * 1e3:.1f} "
                           f"mm of a ball")
        if clearance < cfg.racket_clearance_m:
            return Refusal(RefusalReason.RACKET_IN_PATH,
                           f"a ball comes within {clearance * 1e3:.1f} mm of the plate")
        errors = self.outcome.expected_errors(operation, root, cand, m1, m2, sigma1, sigma2,
                                              clearance, misses)
        return make_plan(self.arm, self.stand, plan_id=self._plan_id(operation, root),
                         operation=operation, root=root, cand=cand, qs=qs, approach_s=approach,
                         run=run, tau1_s=tau1, slack_s=slack, margin_s=cfg.margin_s,
                         t_now_s=t_now_s, models=used, errors=errors)

    def _plan_id(self, operation: str, root: Root) -> int:
        """The last plan's id when this root is its root (re-planning), else a new one."""
        last = self._last
        if (last is not None and last.operation == operation
                and abs(last.t_s - root.t_s) < self.config.root_match_tol_s):
            return last.plan_id
        plan_id = self._next_id
        self._next_id += 1
        return plan_id

    # ------------------------------------------------------------------ kinematics
    def _configurations(self, cand: Candidate, q_now: np.ndarray
                        ) -> StrokeConfigurations | Refusal:
        """Joint angles at P0, the impact and P1 (:class:`StrokeKinematics`: the arm's
        closed-form IK nearest q_now for the impact, or warm-started from the previous plan
        of the same root, then the strike line walked to P0 and P1 on that branch); joint
        limits with the arm's margin and its singularity margin; P0 and P1 within
        ``max_joint_jump_rad`` of the impact configuration."""
        last = self._last
        warm = None
        if last is not None and abs(last.t_s - cand.root.t_s) < self.config.root_match_tol_s:
            warm = (last.q_p0, last.q_impact, last.q_p1)
        sol = self.kinematics.solve(cand.contact_m, cand.p0_m, cand.p1_m, cand.normal, q_now,
                                    warm)
        if isinstance(sol, IkFailure):
            return sol.refusal("stroke")
        for where, q in (("P0", sol.q_p0), ("P1", sol.q_p1)):
            jump = float(np.max(np.abs(q - sol.q_impact)))
            if jump > self.config.max_joint_jump_rad:
                return Refusal(RefusalReason.UNREACHABLE, f"{where}: joints move {jump:.2f} "
                                                          f"rad from the impact configuration")
        return sol

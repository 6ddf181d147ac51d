"""
``controller``: wheelslide (WSP) and wheelskid (WKP) protection, thin over the core.

Subscribes ``driver/torque_demand``, ``vehicle/velocity`` and ``wheel/creep``,
and for the adhesion-seeking references the wheel speed (``wheel/velocity``, or
``sensor/wheel_speed`` with ``speed_source: estimate``) and the actual torques
(``brake/torque``, ``drive/torque``); publishes ``drive/torque_ref``,
``brake/torque_ref``, ``controller/reference`` (every tick) and
``controller/mode`` (on change).  All control logic, the fail-safe rules
included, is :func:`sdbm_ros.core.controller.controller_step`.

Event driven (:mod:`sdbm_ros.core.schedule`): tick k runs when the plant's
sample y_k (vehicle/velocity and wheel/creep stamped t_k) is in; with
``lockstep`` it also waits for demand_k, the wheel speed of t_k and the
torques applied over the last interval (the actuators' answers stamped
t_{k-2}, which the plant applied from t_{k-1} to t_k), exactly as the offline
loop uses them.  A steady-clock watchdog runs the loop in ``fault`` when the
measurements stop (so the brake still gets the full demand), and flags the
demand stale after ``demand_timeout``.
"""

from __future__ import annotations

import math
import re
import time

from .base import PERIODIC_PUB_QOS, run, SdbmNode, STATE_QOS
from .msgs import String, TwistStamped, Vector3Stamped, WrenchStamped
from ..core.controller import (
    check_offset,
    controller_step,
    ControllerState,
    measurement_bounds,
    MODES,
)
from ..core.interface import pack_string, StampedCodec, VECTOR3, WRENCH
from ..core.param_specs import controller_from

#: the mode's number on ``controller/reference`` (docs/interface.md): its place in MODES from 1
MODE_NO = {m: float(i + 1) for i, m in enumerate(MODES)}

# the bounds of the wheel's inputs (speed, torques): only non-finite is rejected there
BIG = 1e12


class ControllerNode(SdbmNode):
    SPEC_KEY = 'controller'

    def __init__(self, **kw):
        super().__init__('controller', **kw)
        # every input's bounds: _bound_inputs, from the core's (demand_max, v_max)
        self.add_input(
            'demand',
            WrenchStamped,
            'driver/torque_demand',
            ('wrench.torque.y',),
            [(-BIG, BIG)],
            self._on_demand,
        )
        # the paper's loop reads the true speed and creep; a WSP on a vehicle, the estimator's
        est = self._vals['speed_source'] == 'estimate'
        self.add_input(
            'v',
            TwistStamped,
            'estimate/velocity' if est else 'vehicle/velocity',
            ('twist.linear.x',),
            [(-BIG, BIG)],
            self._on_sample,
        )
        self.add_input(
            'creep',
            Vector3Stamped,
            'estimate/creep' if est else 'wheel/creep',
            ('vector.x', 'vector.y'),
            [(-BIG, BIG)] * 2,
            self._on_sample,
        )
        self.pub_d = self.create_publisher(WrenchStamped, 'drive/torque_ref', PERIODIC_PUB_QOS)
        self.pub_b = self.create_publisher(WrenchStamped, 'brake/torque_ref', PERIODIC_PUB_QOS)
        self.pub_mode = self.create_publisher(String, 'controller/mode', STATE_QOS)
        self.pub_ref = self.create_publisher(
            Vector3Stamped, 'controller/reference', PERIODIC_PUB_QOS
        )
        self._vec = StampedCodec(VECTOR3)
        # the wheel's speed and the actual torques: the creep-force estimate of the seeking laws
        self.add_input(
            'omega',
            TwistStamped,
            'sensor/wheel_speed' if est else 'wheel/velocity',
            ('twist.angular.y',),
            [(-BIG, BIG)],
            self._on_aux,
        )
        for name, topic in (('T_D', 'drive/torque'), ('T_B', 'brake/torque')):
            self.add_input(name, WrenchStamped, topic, ('wrench.torque.y',), [(-BIG, BIG)],
                           self._on_aux)
        self._codec = StampedCodec(WRENCH)
        # the reference-speed check's clock starts staggered by the SDBM's index (/sdbmK)
        m = re.search(r'(\d+)$', self.get_namespace())
        index = max(1, int(m.group(1))) if m else 1
        self.state = ControllerState(
            check_clock=check_offset(index, self.cfg[0]), sdbm_index=index
        )
        self._bound_inputs()
        self._last_mode = None
        self._mode_log: list[int] = []
        self.mode_changes = 0
        self.last_t = None  # stamp of the last computed tick
        self.measured = False
        self.start_supervision(self._watchdog)

    def build(self, vals):
        return (
            controller_from(vals),
            int(float(vals['stale_timeout']) * 1e9),
            int(float(vals['demand_timeout']) * 1e9),
        )

    def _bound_inputs(self) -> None:
        """
        Reject what the core finds implausible at the inputs (v_max, demand_max), as non-finite.

        A rejected sample never displaces an accepted one (issue #21): an absurd speed from a
        second sender beside the plant changes nothing, as junk does; a measured speed that is
        only ever absurd is a silent plant, ``fault`` after ``stale_timeout`` in wall time, and in
        the lockstep a fault at its tick (its stamp came, without a good sample).  0.12.4 and
        earlier took the absurd sample and faulted on it, where its stamp let the wall-time loop
        compute it, which a sender off the plant's timer grid hit by chance.
        """
        p = self.cfg[0]
        v, s, v_s = measurement_bounds(p)
        self.slots['v'].bounds = (v,)
        self.slots['creep'].bounds = (s, v_s)
        self.slots['demand'].bounds = ((-p.demand_max, p.demand_max),)

    def _post_set(self, params) -> None:
        super()._post_set(params)
        self._bound_inputs()

    # ------------------------------------------------------------- triggers
    def _on_demand(self, stamp: int) -> None:
        if self.lockstep:
            self._advance()

    def _on_aux(self, stamp: int) -> None:
        if self.lockstep:
            self._advance()

    def _wheel_at(self, t: int | None):
        """(omega, T_D, T_B) for the tick stamped ``t`` (wall time: None, the newest)."""
        sl = self.slots
        nan = float('nan')
        if t is None:
            return self._wheel_now(None)
        w = sl['omega'].at(t)
        prev = t - 2 * self.period_ns
        if prev < 0:
            return (w[0] if w else nan, 0.0, 0.0)  # nothing applied yet: the offline loop's zeros
        d, b = sl['T_D'].at(prev), sl['T_B'].at(prev)
        return (w[0] if w else nan, d[0] if d else nan, b[0] if b else nan)

    def _wheel_now(self, stamp: int | None):
        """
        Wall time: the wheel speed of this sample and the torques of two periods before.

        As in the lockstep (:meth:`_wheel_at`); the newest of each when that stamp has not come.
        The newest torques instead of the stamp's made the creep-force estimate 20-50x noisier
        where samples come in bursts (measured on the two-host test's bags: rms error 0.011-0.014
        against 0.0002-0.0006 of a force coefficient of 0.075).  With the wheel and its brake on
        two hosts the seeking still cannot work (the README's "Across hosts").
        """
        sl = self.slots
        nan = float('nan')
        w = (sl['omega'].at(stamp) if stamp is not None else None) or sl['omega'].latest
        prev = None if stamp is None else stamp - 2 * self.period_ns
        d = (sl['T_D'].at(prev) if prev is not None else None) or sl['T_D'].latest
        b = (sl['T_B'].at(prev) if prev is not None else None) or sl['T_B'].latest
        return (w[0] if w else nan, d[0] if d else 0.0, b[0] if b else 0.0)

    def _on_sample(self, stamp: int) -> None:
        if self.lockstep:
            self._advance()
            return
        # wall time: every sample pair (vehicle/velocity and wheel/creep of one stamp) is computed
        # once, in
        # order, also when a burst brings two ticks at once: the loop's filters assume one sample
        # per tick
        v, c = self.slots['v'], self.slots['creep']
        # wall time computes accepted pairs only: a rejected sample of the same stamp (a sender of
        # junk beside the plant) must not turn the plant's good sample into a fault tick; a plant
        # that only sends bad samples is caught by the measurements' watchdog (stale_timeout)
        if v.at(stamp) is None or c.at(stamp) is None or (
            # in order, and at most one tick per period (the plant stamps on its timer's grid, so
            # its samples are a period apart): a sender at 10x the rate (valid samples between
            # the plant's) cannot make the loop, whose filters assume the period, run faster.
            # The allowance for a sender that stamps off the grid is 5 % of the period (with 10 %
            # a flood of valid samples half a millisecond apart set the ticks 4.5 ms apart:
            # 222 Hz, measured); the number is this package's
            self.last_t is not None and stamp < self.last_t + self.period_ns * 19 // 20
        ):
            return
        if self.last_t is not None and stamp > self.last_t + self.period_ns:
            self.stats.missed += (stamp - self.last_t) // self.period_ns - 1
        vv, cc = v.at(stamp), c.at(stamp)
        nan = float('nan')
        self._tick(
            stamp, vv[0] if vv else nan, cc if cc else (nan, nan), wheel=self._wheel_now(stamp)
        )

    def _advance(self) -> None:
        sl = self.slots
        nan = float('nan')
        while True:
            t = self.k_next * self.period_ns
            if not (sl['v'].has(t) and sl['creep'].has(t) and sl['demand'].has(t)):
                return
            prev = t - 2 * self.period_ns
            if not sl['omega'].has(t) or (
                prev >= 0 and not (sl['T_D'].has(prev) and sl['T_B'].has(prev))
            ):
                return
            v, c, d = sl['v'].at(t), sl['creep'].at(t), sl['demand'].at(t)
            self._tick(
                t,
                v[0] if v else nan,
                c if c else (nan, nan),
                demand=(d[0] if d else nan, d is not None),
                wheel=self._wheel_at(t),
            )
            self.k_next += 1

    def _watchdog(self) -> None:
        if self.lockstep or not self.measured:
            return
        _, stale_ns, _ = self.cfg
        now = time.monotonic_ns()
        if not (self.slots['v'].fresh(now, stale_ns) and self.slots['creep'].fresh(now, stale_ns)):
            # the plant is silent: run the loop in fault (full brake demand) so the actuators keep
            # a reference
            self.set_fault(
                'measurements',
                f'no valid vehicle/velocity and wheel/creep for more than {stale_ns / 1e6:.0f} ms',
            )
            nan = float('nan')
            self._tick(self.get_clock().now().nanoseconds, nan, (nan, nan))

    # ----------------------------------------------------------------- tick
    def _tick(
        self,
        t_ns: int,
        v: float,
        creep,
        *,
        demand: tuple[float, bool] | None = None,
        lateness: int = 0,
        wheel: tuple[float, float, float] | None = None,
    ) -> None:
        """
        One controller sample stamped ``t_ns``.

        ``demand`` = (value, valid) in lockstep, else the newest.
        """
        t0 = time.monotonic_ns()
        p, _stale_ns, demand_ns = self.cfg
        dslot = self.slots['demand']
        if math.isfinite(v):
            self.measured = True
        if (
            demand is None
        ):  # wall time: the newest accepted demand, if it is fresh
            have = dslot.latest is not None
            value = dslot.latest[0] if have else 0.0
            # before the driver has ever spoken the controller idles (start-up); once heard, losing
            # it is a fault. A rejected demand changes nothing: only the absence of a good one
            # for demand_timeout is a fault (issue #21). 0.12.0 and earlier also faulted on a
            # rejected demand with no good one for two periods, to catch a broken driver at
            # once; after a stall of this process the callbacks of the samples that waited run
            # in any order across topics, so a tick could run after a junk demand and before the
            # good one queued beside it (measured: truncated payloads from a second sender, a
            # busy loop on one core: two faults of one tick each in 1.5 s). A driver that sends
            # only junk is a silent driver, caught after demand_timeout
            ok = not have or dslot.fresh(t0, demand_ns)
        else:
            value, ok = demand
        s_R, v_s_R = self.state.s_ref, self.state.v_s_ref
        if not self.measured and dslot.latest is None:
            T_D, T_B, mode = 0.0, 0.0, 'idle'  # start-up: nothing measured and nothing asked
        else:
            s, v_s = creep
            out, self.state = controller_step(
                self.state, value, v, s, v_s, p, demand_valid=ok, wheel=wheel
            )
            T_D, T_B, mode = out.T_D_ref, out.T_B_ref, out.mode
            s_R, v_s_R = out.s_ref, out.v_s_ref
        if math.isfinite(v):
            self.set_fault('measurements', None)
        self.set_fault(
            'demand',
            None
            if ok
            else f'driver/torque_demand invalid or older than {demand_ns / 1e6:.0f} ms: braking '
                 'with '
            f'{max(self.state.last_brake_demand, p.failsafe_brake):.0f} N m',
        )
        self.emit(self.pub_d, self._codec.pack(t_ns, (0.0, 0.0, 0.0, 0.0, T_D, 0.0)))
        self.emit(self.pub_b, self._codec.pack(t_ns, (0.0, 0.0, 0.0, 0.0, T_B, 0.0)))
        if math.isfinite(s_R):  # the references the loops used (nan before the first sample)
            # with the mode, stamped on the plant's timeline (controller/mode is a String)
            self.emit(self.pub_ref, self._vec.pack(t_ns, (s_R, v_s_R, MODE_NO[mode])))
        if mode != self._last_mode:
            self.pub_mode.publish(pack_string(mode))  # state: latched, not re-sent
            self.mode_changes += 1
            self._log_mode(self._last_mode, mode)
            self._last_mode = mode
        self.last_t = t_ns
        self.stats.tick(lateness, time.monotonic_ns() - t0)

    def _log_mode(self, old, new) -> None:
        # rate-limited: a loop at its limit can switch label every few samples (see
        # docs/interface.md)
        now = time.monotonic_ns()
        self._mode_log = [t for t in self._mode_log if now - t < 1_000_000_000]
        if len(self._mode_log) < 5:
            self.get_logger().info(f'mode {old} -> {new}')
        elif len(self._mode_log) == 5:
            self.get_logger().info(
                'mode changes: more than 5 in 1 s; logging paused (the count is on /diagnostics)'
            )
        self._mode_log.append(now)

    def diagnostic_values(self):
        return {
            'mode': self._last_mode or '',
            'mode_changes': self.mode_changes,
            'vent_time_s': self.state.vent_time,
        }


def main(args=None):
    raise SystemExit(run(lambda: ControllerNode(), args))


if __name__ == '__main__':
    main()

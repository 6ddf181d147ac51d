"""
``driver``: plays a scenario as the torque demand ``driver/torque_demand``.

Event driven: it answers each plant sample ``vehicle/velocity`` (stamped t_k)
with the demand of t_k, stamped t_k (:mod:`sdbm_ros.core.schedule`).

Wall time: waits until the loop is connected (every hop of the loop has its
publisher and subscriber on the graph) and the plant ticks, then starts the
scenario clock.  Lockstep (simulated time):
the scenario starts at t = 0 of the simulated clock.  Publishes
``driver/status`` (``waiting``, ``running``, ``finished``, and ``interrupted`` when the node
stops before its scenario finished; on change, latched)
so a launcher knows when the run is over (the scenario's ``end``
conditions: standstill hold or max duration).  It compares the plant's
recorded rail condition (``plant/parameters``) with its scenario's and
raises the ``rail_condition`` fault (WARN log, ``/diagnostics``) when they
differ.
"""

from __future__ import annotations

import time

from .base import PERIODIC_PUB_QOS, run, SdbmNode, STATE_QOS
from .msgs import String, TwistStamped, WrenchStamped
from ..core.interface import pack_string, PARAMETERS, StampedCodec, WRENCH
from ..core.scenario import load_scenario


class DriverNode(SdbmNode):
    SPEC_KEY = 'driver'

    def __init__(self, **kw):
        super().__init__('driver', **kw)
        self.scenario = self.cfg
        self.pub = self.create_publisher(WrenchStamped, 'driver/torque_demand', PERIODIC_PUB_QOS)
        self.pub_status = self.create_publisher(String, 'driver/status', STATE_QOS)
        self._codec = StampedCodec(WRENCH)
        self.add_input(
            'v', TwistStamped, 'vehicle/velocity', ('twist.linear.x',), [(-1e12, 1e12)], self._on_v
        )
        self.t0_ns = 0 if self.lockstep else None
        self.last_t = None
        self.finished_ns = None
        self.stopped_since = None
        self.status = None
        self.start_delay_ns = int(self._vals['start_delay'] * 1e9)
        self._status('waiting')
        # the plant's rail condition must be the scenario's: a driver started by hand with another
        # scenario than the plant's would otherwise run on other rails without a word
        from rcl_interfaces.msg import ParameterEvent

        self.create_subscription(
            ParameterEvent,
            f'{self._vals["plant"].rstrip("/")}/{PARAMETERS}',
            self._on_plant_params,
            STATE_QOS,
        )
        self.start_supervision()

    def _on_plant_params(self, ev) -> None:
        got = {
            p.name[len('creep.'):]: p.value.double_value
            for p in (*ev.new_parameters, *ev.changed_parameters)
            if p.name.startswith('creep.')
        }
        want = self.scenario.creep.as_dict()
        diff = [
            f'{k} {got[k]:g} (scenario {v:g})'
            for k, v in want.items()
            if k in got and abs(got[k] - v) > 1e-9 * max(1.0, abs(v))
        ]
        self.set_fault(
            'rail_condition',
            f"the plant's rail condition is not scenario {self.scenario.name!r}'s: "
            + ', '.join(diff)
            + "; start the plant with the scenario's creep (sdbm launch does)"
            if diff
            else None,
        )

    def build(self, vals):
        return load_scenario(vals['scenario'])

    def _on_v(self, stamp: int) -> None:
        slot = self.slots['v']
        if self.lockstep:
            self.in_order(slot, lambda t, v: self._tick(t, v[0] if v is not None else None))
        elif stamp != self.last_t:
            self._tick(stamp, slot.latest[0])

    def _tick(self, now_ns: int, v: float | None) -> None:
        t_cpu = time.monotonic_ns()
        sc = self.scenario
        self.last_t = now_ns
        if self.t0_ns is None and self._loop_connected():
            self.t0_ns = now_ns + self.start_delay_ns
            self.get_logger().info(f'graph connected: scenario {sc.name!r} starts')
        if self.t0_ns is None or now_ns < self.t0_ns:
            self.emit(self.pub, self._codec.pack(now_ns, (0.0,) * 6))
            self.stats.tick(0, time.monotonic_ns() - t_cpu)
            return
        t = (now_ns - self.t0_ns) / 1e9
        demand = sc.demand_at(t)
        self.emit(self.pub, self._codec.pack(now_ns, (0.0, 0.0, 0.0, 0.0, demand, 0.0)))
        if v is not None and v <= sc.v_stop:
            self.stopped_since = t if self.stopped_since is None else self.stopped_since
        else:
            self.stopped_since = None
        if self.status != 'finished' and sc.is_finished(
            t, v if v is not None else 0.0, self.stopped_since
        ):
            self.get_logger().info(f'scenario {sc.name!r} finished at t = {t:.2f} s')
            self.finished_ns = now_ns  # the sample's stamp: where the check says the run ended
            self._status('finished')
        elif self.status == 'waiting':
            self._status('running')
        self.stats.tick(0, time.monotonic_ns() - t_cpu)

    # : the loop is connected when these have publishers and subscribers (graph queries: no data
    # traffic)
    LOOP = (
        ('drive/torque_ref', 'drive'),
        ('brake/torque_ref', 'brake'),
        ('drive/torque', 'plant or vehicle'),
        ('brake/torque', 'plant or vehicle'),
        ('driver/torque_demand', 'controller'),
    )

    def _loop_connected(self) -> bool:
        return all(
            self.count_publishers(t) > 0 and self.subscribers(t) > 0 for t, _ in self.LOOP
        )

    def final_report(self) -> None:
        """At shutdown: a scenario that has not finished was interrupted (status, then report)."""
        if self.status != 'finished':
            self._final = True
            self._status('interrupted')
        super().final_report()

    def _status(self, text: str) -> None:
        if text != self.status:
            self.status = text
            self.pub_status.publish(pack_string(text))  # state: latched, not re-sent
            if (
                self._diag is not None
            ):  # the launcher's summary gets the scenario time of the change at once
                self._publish_diagnostics()

    def diagnostic_values(self):
        return {
            'status': self.status or '',
            # the stamp of the sample at which the scenario finished [ns] (0: not yet)
            'finished_stamp_ns': self.finished_ns or 0,
            'scenario_t': 0.0
            if self.t0_ns is None or self.last_t is None
            else max(0.0, (self.last_t - self.t0_ns) / 1e9),
        }


def main(args=None):
    raise SystemExit(run(lambda: DriverNode(), args))


if __name__ == '__main__':
    main()

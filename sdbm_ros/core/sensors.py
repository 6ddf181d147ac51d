"""
What a WSP really measures: a wheel-speed encoder per SDBM and an optional Doppler radar.

The paper's controller reads the vehicle speed v exactly; a real WSP never has it.  These
models turn the simulator's true states into sensor readings, sample by sample, deterministic
for a given seed (an offline run and a graph run see the same noise).

Encoder (one per wheel): a toothed wheel of ``pulses_per_rev`` teeth whose edges the
electronics time-stamp (period measurement, as WSP speed channels do): the speed is the angle of
the edges seen in the last ``window`` samples over the time between the first and the last of
them, omega = 2 pi (edges - 1) / (pulses_per_rev (t_last - t_first)), with the edge times
quantised to ``timer_us``.  With fewer than two edges in the window (low speed) it is the one
tooth pitch over the time since the last edge seen, a bound that falls to 0 at standstill.
Then Gaussian noise of ``noise`` [rad/s] and a transport ``delay`` of whole samples.
``pulses_per_rev = 0`` is an ideal encoder (the true speed plus noise and delay).

Radar (one per vehicle): v_meas = v (1 + scale_error) + noise [m/s], missing while it drops
out.  A dropout starts with probability ``dropout_rate`` Ts per sample (``dropout_rate`` [1/s])
and lasts ``dropout_s`` [s].
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math
import random


@dataclass(frozen=True)
class EncoderParams:
    """Wheel-speed sensor: teeth, window [samples], timer [us], noise [rad/s], delay [samples]."""

    pulses_per_rev: int = 100
    window: int = 1
    timer_us: float = 1.0
    noise: float = 0.005
    delay: int = 1


@dataclass(frozen=True)
class RadarParams:
    """Doppler radar: on or off, noise [m/s], scale error [-], dropouts [1/s] of dropout_s."""

    enabled: bool = False
    noise: float = 0.05
    scale_error: float = 0.0
    dropout_rate: float = 0.2
    dropout_s: float = 0.5


class Encoder:
    """One wheel's encoder: :meth:`sample` once per tick with the wheel's true angle."""

    def __init__(self, p: EncoderParams, Ts: float, seed: int, omega0: float = 0.0):
        """``omega0``: the wheel has turned at this speed [rad/s] before t = 0 (steady start)."""
        self.p = p
        self.Ts = Ts
        self.rng = random.Random(seed)
        self.edges: deque[float] = deque()  # edge times [s]
        self.prev: tuple[float, float] | None = None  # (t, angle) of the last tick
        self.out: deque[float] = deque([max(omega0, 0.0)] * p.delay, maxlen=p.delay + 1)
        if p.pulses_per_rev > 0 and omega0 > 0.0:
            pitch = 2.0 * math.pi / p.pulses_per_rev
            t_edge = pitch / omega0
            n = min(int(p.window * Ts / t_edge) + 2, 10000)
            self.edges.extend(-(j + 1) * t_edge for j in reversed(range(n)))  # the last one at -t
            self.prev = (0.0, 0.0)

    def _edges(self, t: float, angle: float) -> None:
        p = self.p
        pitch = 2.0 * math.pi / p.pulses_per_rev
        if self.prev is not None:
            t0, a0 = self.prev
            j0, j1 = math.floor(a0 / pitch), math.floor(angle / pitch)
            q = p.timer_us * 1e-6
            for j in range(j0 + 1, j1 + 1):  # the teeth that passed since the last tick
                te = t0 + (j * pitch - a0) / (angle - a0) * (t - t0)
                te = round(te / q) * q if q > 0 else te
                self.edges.append(min(te, t))  # the timer's tick, never after the sample
        self.prev = (t, angle)
        keep = t - self.p.window * self.Ts
        while len(self.edges) > 2 and self.edges[1] < keep:
            self.edges.popleft()

    def sample(self, t: float, angle: float, omega: float) -> float:
        """Return the measured angular velocity [rad/s] at ``t`` [s] (true ``angle`` [rad])."""
        p = self.p
        if p.pulses_per_rev > 0:
            self._edges(t, angle)
            pitch = 2.0 * math.pi / p.pulses_per_rev
            e = self.edges
            inside = [x for x in e if x >= t - p.window * self.Ts]
            if len(inside) >= 2 and inside[-1] > inside[0]:
                w = pitch * (len(inside) - 1) / (inside[-1] - inside[0])
            elif e:
                # slower than one tooth per window: the bound since the last edge, and the last
                # tooth period
                w = pitch / max(t - e[-1], 1e-9)
                if len(e) >= 2 and e[-1] > e[-2]:
                    w = min(w, pitch / (e[-1] - e[-2]))
            else:
                w = 0.0  # no edge yet: standing
        else:
            w = omega
        if p.noise > 0.0:
            w += self.rng.gauss(0.0, p.noise)
        self.out.append(max(w, 0.0))
        return self.out[0]  # the reading of `delay` samples ago


class Radar:
    """The vehicle's ground-speed radar: :meth:`sample` returns m/s or None in a dropout."""

    def __init__(self, p: RadarParams, Ts: float, seed: int):
        self.p = p
        self.Ts = Ts
        self.rng = random.Random(seed)
        self.out_left = 0.0  # dropout time left [s]

    def sample(self, v: float) -> float | None:
        """Return the radar's speed reading [m/s] of this tick, or None while it is out."""
        p = self.p
        if not p.enabled:
            return None
        u = self.rng.random()
        if self.out_left > 0.0:
            self.out_left -= self.Ts
            return None
        if u < p.dropout_rate * self.Ts:
            self.out_left = p.dropout_s - self.Ts
            return None
        return max(v * (1.0 + p.scale_error) + self.rng.gauss(0.0, p.noise), 0.0)


@dataclass(frozen=True)
class Sensors:
    """The vehicle's sensors: one encoder per wheel, an optional radar, and their seed."""

    encoder: EncoderParams = EncoderParams()
    radar: RadarParams = RadarParams()
    seed: int = 1


def encoder_seed(seed: int, index: int) -> int:
    """Return the noise seed of SDBM ``index``'s encoder (the vehicle node uses the same)."""
    return seed * 1000 + index

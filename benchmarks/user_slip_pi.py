"""A user's slip PI controller in plain Python, for bench_closed_loop.py's "python" section.

It is named in a scenario as ``kind = "python"``, ``object = "user_slip_pi:SlipPI"``.
"""

from __future__ import annotations

from typing import Any

import numba


class SlipPI:
    """PI on the slip error with a clamped integral (no abslab base class: duck-typed)."""

    signal_names = ("integral",)

    def __init__(self, kp: float = 3000.0, ki: float = 60000.0) -> None:
        self.kp, self.ki = kp, ki

    def reset(self, *, Ts: float, command_range: tuple[float, float], rng: Any = None) -> None:
        """Start a run: the sampling period, the command range, a zero integral."""
        self.Ts, (self.lo, self.hi), self.i = Ts, command_range, 0.0

    def step(self, m: Any) -> float:
        """The brake torque for this sample's measurement."""
        e = m.slip_ref - m.slip
        self.i = min(max(self.i + self.ki * e * self.Ts, self.lo), self.hi)
        return self.kp * e + self.i

    def signals(self) -> tuple[float]:
        """The recorded internal signal: the integral."""
        return (self.i,)


@numba.njit
def slip_pi_jit(state: Any, params: Any, m: Any, ctx: Any) -> float:
    """The same PI as a numba-jitted step over a state array (abslab.JitController)."""
    e = m.slip_ref - m.slip
    state[0] = min(max(state[0] + params[1] * e * ctx.Ts, ctx.u_min), ctx.u_max)
    return params[0] * e + state[0]

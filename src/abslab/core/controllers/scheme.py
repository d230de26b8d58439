"""The paper's block diagram (its Fig. 2), used with and without the neuro-fuzzy network.

Per sample, with e = λd − λ::

    ė  = filtered backward difference of e     (first order, time constant derivative_tf)
    τc = kD ė + kP e                           PD law (6), also the learning error
    τn = TS network of (e/e_scale, ė/de_scale) eq. (8); 0 without the network
    τ  = τc − τn                               eq. (12)
    u  = k_out τ + k_int ∫τ dt                 the common integrating block

The integrating block is the one the paper places "after the summing junction"; its Fig. 2
calls its two gains α and β, which are *not* the learning gain α of eqs. (16)-(19): here they
are ``k_out`` (pass-through) and ``k_int`` (integral).  The integral is updated by backward
Euler and frozen while the command is saturated in the direction τ pushes it (conditional
integration, a standard anti-windup; the paper does not say).

Without the network the same class is "PID alone": PD followed by the integrating block.

``production`` (:mod:`abslab.core.controllers.supervisor`) wraps either in the layers that
make it buildable on a car's ECU (filtered slip, a lock supervisor, a μ-jump ramp) without
touching the law: the presets ``pid_production`` and ``neurofuzzy_production``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from abslab.core.controllers.base import CompiledController, Measurement, StepContext, register_step
from abslab.core.controllers.registry import ControllerEntry, register
from abslab.core.controllers.supervisor import (
    HANDS_BACK,
    HOLDS,
    SUPERVISOR_SIGNALS,
    SupervisorConfig,
    SupervisorKernel,
    dump_target,
    handed_back,
    holding,
    jump_ramp,
    record,
    sense,
    supervisor_kernel,
    supervisor_state,
)
from abslab.core.fuzzy import Layout, Net, initial_theta, ts_output
from abslab.core.kinds import slots
from abslab.core.learning import COUNTER_NAMES, LawInput, LawKernel, LearningLaw, law_step
from abslab.core.metrics import learning_metrics
from abslab.core.params import ParamModel
from abslab.errors import ConfigError

if TYPE_CHECKING:
    from abslab.core.result import Result

Array = NDArray[np.float64]

# --- the paper study's gains (docs/paper.md says how they were chosen) ---------------------
PAPER_KP = 1.0
PAPER_KD = 0.02
PAPER_K_OUT = 30.0
PAPER_K_INT = 1000.0
PAPER_DERIVATIVE_TF = 0.002


class PIDConfig(ParamModel):
    """The paper's PD law followed by the common integrating block ("PID alone")."""

    error_prefix: ClassVar[str] = "controller"
    kind: Literal["pid"]
    kp: float = Field(PAPER_KP, ge=0, description="proportional gain of the PD law (6)")
    kd: float = Field(PAPER_KD, gt=0, description="derivative gain of the PD law (6)")
    k_out: float = Field(PAPER_K_OUT, ge=0, description="pass-through gain of the integrator")
    k_int: float = Field(PAPER_K_INT, ge=0, description="integral gain of the integrator")
    derivative_tf: float = Field(PAPER_DERIVATIVE_TF, ge=0,
                                 description="time constant of the ė filter [s]; 0: raw")
    production: SupervisorConfig | None = Field(
        None, description="the production layers (filtered slip, lock supervisor, μ-jump "
                          "detector; abslab.core.controllers.supervisor); None: the paper's "
                          "bare scheme")


class NetworkConfig(ParamModel):
    """Size, input scaling and initial parameters of the TS network."""

    error_prefix: ClassVar[str] = "network"
    I: int = Field(3, ge=1, le=15, description="memberships on e")
    J: int = Field(3, ge=1, le=15, description="memberships on ė")
    e_scale: float = Field(0.2, gt=0, description="x1 = e / e_scale")
    de_scale: float = Field(5.0, gt=0, description="x2 = ė / de_scale [1/s]")
    span: float = Field(1.0, gt=0, description="initial centres evenly on [−span, span]")
    sigma0: float | None = Field(None, gt=0, description="initial widths; None: the spacing")
    f0: float = Field(0.0, description="initial consequents")
    initial: str | None = Field(
        None, description="an .fll or .fis file with the initial network (replaces span, "
                          "sigma0 and f0; its sizes must be I and J)")
    freeze_when_saturated: bool = Field(
        True, description="skip learning while the command is saturated (not in the paper)")
    learning: LearningLaw = Field(default_factory=LearningLaw)


class NeuroFuzzyConfig(PIDConfig):
    """The paper's scheme: PID diagram plus the neuro-fuzzy feedback controller."""

    kind: Literal["neurofuzzy"]  # type: ignore[assignment]
    network: NetworkConfig = Field(default_factory=NetworkConfig)


class NetworkSpec:
    """The neuro-fuzzy feedback controller's network, its initial parameters and its law.

    Parameters
    ----------
    I, J
        Number of memberships on e and on ė.
    law
        The sliding-mode learning law and its bounds.
    e_scale, de_scale
        Input scaling: x1 = e / e_scale, x2 = ė / de_scale (the slip error is only about
        ±0.2 wide, so unscaled memberships on [−1, 1] would be mostly idle).
    theta0
        Initial parameters; default: centres evenly on [−1, 1], widths equal to the spacing,
        consequents 0 (the network starts silent and the PD controller in charge).
    freeze_when_saturated
        Skip the learning step while the command is saturated on the side the step would push
        it (the anti-windup of the network, like the integral's).  Not in the paper, whose
        theorem assumes the loop unsaturated; counted in the ``frozen_sat`` signal.
    """

    def __init__(
        self,
        I: int = 3,
        J: int = 3,
        *,
        law: LearningLaw | None = None,
        e_scale: float = 0.2,
        de_scale: float = 5.0,
        theta0: Array | None = None,
        freeze_when_saturated: bool = True,
    ) -> None:
        cfg = NetworkConfig(I=I, J=J, e_scale=e_scale, de_scale=de_scale,
                            freeze_when_saturated=freeze_when_saturated,
                            learning=law if law is not None else LearningLaw())
        self.freeze_when_saturated = cfg.freeze_when_saturated
        self.layout = Layout(cfg.I, cfg.J)
        self.law = cfg.learning
        self.e_scale, self.de_scale = cfg.e_scale, cfg.de_scale
        th = initial_theta(self.layout) if theta0 is None else np.array(theta0, dtype=float)
        if th.shape != (self.layout.size,):
            raise ConfigError(
                f"network.theta0 has shape {th.shape}: expected ({self.layout.size},) for "
                f"I = {I}, J = {J}"
            )
        if not np.all(np.isfinite(th)):
            raise ConfigError("network.theta0: every parameter must be finite")
        self.theta0 = th

    @classmethod
    def from_config(cls, n: NetworkConfig) -> NetworkSpec:
        """The network of a validated ``[controller.network]`` table."""
        layout = Layout(n.I, n.J)
        if n.initial is not None:
            theta0 = _network_file(n)
        else:
            theta0 = initial_theta(layout, span=n.span, sigma=n.sigma0, f0=n.f0)
        return cls(n.I, n.J, law=n.learning, e_scale=n.e_scale, de_scale=n.de_scale,
                   theta0=theta0, freeze_when_saturated=n.freeze_when_saturated)


#: The scenario field of the network file (its errors name it).
INITIAL_NETWORK_FIELD = "controller.network.initial"


def _network_file(n: NetworkConfig) -> Array:
    """θ of ``network.initial``: its memberships, in physical units, on this scaling."""
    from abslab.interop.fuzzy_files import import_network

    assert n.initial is not None
    net = import_network(n.initial, e_scale=n.e_scale, de_scale=n.de_scale,
                         field=INITIAL_NETWORK_FIELD)
    if (net.layout.I, net.layout.J) != (n.I, n.J):
        raise ConfigError(
            f"{INITIAL_NETWORK_FIELD} = '{n.initial}': a {net.layout.I}x{net.layout.J} "
            f"network; controller.network.I = {n.I}, controller.network.J = {n.J} must "
            "match it")
    return net.theta


#: The scheme's state vector.
SchemeSlot = slots("SchemeSlot", ("e_prev", "have_prev", "de", "x2_prev", "integral",
                                  "alpha", "frozen"))
#: The scheme's recorded signals, in the order of its signal vector; with the network they
#: are followed by the counters of :data:`abslab.core.learning.COUNTER_NAMES` and θ.
BASE_SIGNALS = ("e", "de", "tau_c", "tau_n", "tau", "integral", "S_p")
NET_SIGNALS = ("x1", "x2", "alpha", "frozen_sat")
SchemeSignal = slots("SchemeSignal", BASE_SIGNALS + NET_SIGNALS)
_ST, _SIG = SchemeSlot, SchemeSignal
_COUNTERS_AT = len(SchemeSignal)
_THETA_AT = _COUNTERS_AT + len(COUNTER_NAMES)


class SchemeGains(NamedTuple):
    """The block diagram's constants (see :class:`SlipControlScheme`).

    ``a_filter`` = derivative_tf / (derivative_tf + Ts) is the ė filter's pole; ``network``
    says whether the neuro-fuzzy controller is on, ``freeze`` whether its learning stops
    under saturation.
    """

    kp: float
    kd: float
    k_out: float
    k_int: float
    a_filter: float
    e_scale: float
    de_scale: float
    network: bool
    freeze: bool


class SchemeSpec(NamedTuple):
    """The compiled scheme: gains, state (:data:`SchemeSlot`), guard counts, network, law.

    ``sup`` and ``sup_state`` are the production layers and their state
    (:mod:`abslab.core.controllers.supervisor`; off for the paper's bare scheme).
    """

    gains: SchemeGains
    state: Array
    counts: NDArray[np.int64]
    net: Net
    law: LawKernel
    sup: SupervisorKernel
    sup_state: Array


@register_step(SchemeSpec)
def scheme_step(spec: SchemeSpec, m: Measurement, ctx: StepContext, sig: Array,
                row: int) -> float:
    """One sample of the block diagram; returns the command, writes the signals to ``sig[row]``.

    ``spec.net.theta`` is updated in place by the learning law when the network is on.
    """
    g, st = spec.gains, spec.state
    sup, sst = spec.sup, spec.sup_state
    ts = ctx.Ts
    lam, a_w, ref = sense(sup, sst, m.slip, m.wheel_speed, m.slip_ref, ts)
    e = ref - lam
    if st[_ST.HAVE_PREV] > 0.5:
        st[_ST.DE] = g.a_filter * st[_ST.DE] + (1.0 - g.a_filter) * (e - st[_ST.E_PREV]) / ts
    st[_ST.E_PREV] = e
    st[_ST.HAVE_PREV] = 1.0
    de = st[_ST.DE]
    tau_c = g.kd * de + g.kp * e
    x1 = 0.0
    x2 = 0.0
    tau_n = 0.0
    if g.network:
        x1 = e / g.e_scale
        x2 = de / g.de_scale
        tau_n = ts_output(spec.net, x1, x2)
    tau = tau_c - tau_n
    held = holding(sup, sst, lam, a_w, ref, m.vehicle_speed)
    integral = st[_ST.INTEGRAL] + ts * tau
    if held == HOLDS:
        integral = st[_ST.INTEGRAL]
    elif sup.on and g.k_int > 0.0:
        if held == HANDS_BACK:
            integral = (handed_back(sst) - g.k_out * tau) / g.k_int
        else:
            integral += jump_ramp(sup, sst, e, m.vehicle_speed, ctx.u_max - ctx.u_min,
                                  ts) / g.k_int
    u = g.k_out * tau + g.k_int * integral
    sat_hi = u > ctx.u_max
    sat_lo = u < ctx.u_min
    if held != HANDS_BACK and ((sat_hi and tau > 0.0) or (sat_lo and tau < 0.0)):
        integral = st[_ST.INTEGRAL]
        u = g.k_out * tau + g.k_int * integral
    if held == HOLDS:
        u = dump_target(sup, sst, ctx.u_min, ctx.u_max - ctx.u_min, ts)
    record(sup, sst, u, a_w, ref, sig, row)
    st[_ST.INTEGRAL] = integral
    sig[row, _SIG.E], sig[row, _SIG.DE], sig[row, _SIG.TAU_C] = e, de, tau_c
    sig[row, _SIG.TAU_N], sig[row, _SIG.TAU], sig[row, _SIG.INTEGRAL] = tau_n, tau, integral
    sig[row, _SIG.S_P] = de + g.kp / g.kd * e
    if g.network:
        theta, counts = spec.net.theta, spec.counts
        dx1 = de / g.e_scale
        dx2 = (x2 - st[_ST.X2_PREV]) / ts
        st[_ST.X2_PREV] = x2
        for k in range(theta.size):
            sig[row, _THETA_AT + k] = theta[k]
        # Learning moves τ towards sgn(τc); while the command is saturated on that side the
        # move cannot act and would only wind the network up (see freeze_when_saturated);
        # while the supervisor holds the brake the command is not the network's at all.
        if g.freeze and ((sat_hi and tau_c > 0.0) or (sat_lo and tau_c < 0.0)):
            st[_ST.FROZEN] += 1.0
        elif held != HOLDS:
            st[_ST.ALPHA] = law_step(spec.law, spec.net, st[_ST.ALPHA],
                                     LawInput(x1, x2, dx1, dx2, tau_c), ts, counts, True)
        sig[row, _SIG.X1], sig[row, _SIG.X2] = x1, x2
        sig[row, _SIG.ALPHA], sig[row, _SIG.FROZEN_SAT] = st[_ST.ALPHA], st[_ST.FROZEN]
        for k in range(counts.size):
            sig[row, _COUNTERS_AT + k] = float(counts[k])
    return float(u)


_NO_LAW = LearningLaw().kernel()


class SlipControlScheme(CompiledController):
    """PD + optional neuro-fuzzy feedback controller + common integrating block.

    Parameters
    ----------
    kp, kd
        PD gains of eq. (6) (kd > 0 so that χ = kp/kd is defined).
    k_out, k_int
        Gains of the common integrating block (the paper's Fig. 2 α, β; see module doc).
    derivative_tf
        Time constant of the first-order filter on the backward difference of e [s];
        0 for the raw difference.
    network
        ``None`` for "PID alone"; otherwise the network to train online.
    production
        The production layers (:class:`~abslab.core.controllers.supervisor.SupervisorConfig`:
        filtered slip, lock supervisor, μ-jump detector); ``None``: the paper's bare scheme.
    radius
        The wheel radius [m] the supervisor's wheel acceleration uses (the plant's; the
        layers' own ``radius`` wins when set).
    """

    step_fn = scheme_step
    _spec: SchemeSpec

    def __init__(
        self,
        *,
        kp: float = PAPER_KP,
        kd: float = PAPER_KD,
        k_out: float = PAPER_K_OUT,
        k_int: float = PAPER_K_INT,
        derivative_tf: float = PAPER_DERIVATIVE_TF,
        network: NetworkSpec | None = None,
        production: SupervisorConfig | None = None,
        radius: float = 0.31,
    ) -> None:
        self.config = PIDConfig(kind="pid", kp=kp, kd=kd, k_out=k_out, k_int=k_int,
                                derivative_tf=derivative_tf, production=production)
        c = self.config
        self.production = c.production
        self.radius = float(radius)
        self.kp, self.kd, self.k_out, self.k_int = c.kp, c.kd, c.k_out, c.k_int
        self.derivative_tf = c.derivative_tf
        self.network = network
        self.name = "pid" if network is None else "neurofuzzy"
        names = list(BASE_SIGNALS)
        if network is not None:
            names += [*NET_SIGNALS, *COUNTER_NAMES, *network.layout.names()]
            lay = network.layout
            self.signal_vectors = {"theta": {"layout": "ts_network", "I": lay.I, "J": lay.J,
                                             "columns": lay.names()}}
        self._signals_at = len(names)
        if self.production is not None:
            names += list(SUPERVISOR_SIGNALS)
        self.signal_names = tuple(names)

    @property
    def chi(self) -> float:
        """Slope χ = kP/kD of the sliding line S_p = ė + χ e (eq. 15, 31)."""
        return self.kp / self.kd

    def make_spec(self) -> SchemeSpec:  # noqa: D102
        net = self.network
        af = self.derivative_tf / (self.derivative_tf + self.Ts)
        gains = SchemeGains(
            self.kp, self.kd, self.k_out, self.k_int, af,
            1.0 if net is None else net.e_scale, 1.0 if net is None else net.de_scale,
            net is not None, net is not None and net.freeze_when_saturated,
        )
        state = np.zeros(len(SchemeSlot))
        counts = np.zeros(len(COUNTER_NAMES), dtype=np.int64)
        if net is None:
            layout, theta, law = Layout(1, 1), np.zeros(0), _NO_LAW
            network = Net(0, 0, theta, layout.buffers())
        else:
            theta = net.theta0.copy()
            network = net.layout.net(theta)
            law = net.law.kernel()
            state[_ST.ALPHA] = net.law.alpha
        sup = supervisor_kernel(self.production, radius=self.radius,
                                signals_at=self._signals_at)
        return SchemeSpec(gains, state, counts, network, law, sup, supervisor_state())

    @property
    def theta(self) -> Array:
        """The network's parameters θ now (updated in place while it learns)."""
        return self._spec.net.theta

    @property
    def alpha(self) -> float:
        """Current learning gain (changes only with an adaptive law)."""
        return float(self._spec.state[_ST.ALPHA])

    @property
    def counts(self) -> NDArray[np.int64]:
        """Guard and projection counts so far (see :data:`abslab.core.learning.COUNTER_NAMES`)."""
        return self._spec.counts

    def describe(self) -> dict[str, object]:  # noqa: D102
        d: dict[str, object] = {
            "kind": self.name, "kp": self.kp, "kd": self.kd, "k_out": self.k_out,
            "k_int": self.k_int, "derivative_tf": self.derivative_tf,
        }
        if self.network is not None:
            net = self.network
            d["network"] = {
                "I": net.layout.I, "J": net.layout.J, "e_scale": net.e_scale,
                "de_scale": net.de_scale, "theta0": net.theta0.tolist(),
                "freeze_when_saturated": net.freeze_when_saturated,
                "law": net.law.model_dump(),
            }
        if self.production is not None:
            d["production"] = self.production.model_dump()
        return d


def PID(*, kp: float = PAPER_KP, kd: float = PAPER_KD, k_out: float = PAPER_K_OUT,
        k_int: float = PAPER_K_INT,
        derivative_tf: float = PAPER_DERIVATIVE_TF) -> SlipControlScheme:
    """The paper's "PID alone": PD law (6) followed by the common integrating block."""
    return SlipControlScheme(kp=kp, kd=kd, k_out=k_out, k_int=k_int, derivative_tf=derivative_tf)


def NeuroFuzzy(*, kp: float = PAPER_KP, kd: float = PAPER_KD, k_out: float = PAPER_K_OUT,
               k_int: float = PAPER_K_INT, derivative_tf: float = PAPER_DERIVATIVE_TF,
               network: NetworkSpec | None = None) -> SlipControlScheme:
    """The paper's scheme: PD + neuro-fuzzy feedback controller + common integrating block."""
    return SlipControlScheme(kp=kp, kd=kd, k_out=k_out, k_int=k_int,
                             derivative_tf=derivative_tf,
                             network=network if network is not None else NetworkSpec())


def _gains(c: PIDConfig) -> dict[str, Any]:
    return {"kp": c.kp, "kd": c.kd, "k_out": c.k_out, "k_int": c.k_int,
            "derivative_tf": c.derivative_tf}


def _radius(plant: Any) -> float:
    """The plant's wheel radius, for the production layers (the rig's too)."""
    return float(getattr(plant, "r_wheel", 0.31))


def _build_pid(cfg: PIDConfig, plant: Any) -> SlipControlScheme:
    return SlipControlScheme(**_gains(cfg), production=cfg.production, radius=_radius(plant))


def _build_nf(cfg: NeuroFuzzyConfig, plant: Any) -> SlipControlScheme:
    return SlipControlScheme(**_gains(cfg), network=NetworkSpec.from_config(cfg.network),
                             production=cfg.production, radius=_radius(plant))


# The rig's presets are the paper scenario's; the quarter car's come from a small grid on the
# dry-asphalt 100 km/h and compact-snow 20 m/s stops (docs/standard-tests.md).
_QC_GAINS = {"kp": 1.0, "kd": 0.02, "k_out": 3000.0, "k_int": 100000.0}
#: The gains ``abslab tune`` searches: dotted field -> (low, high, log scale).
_PID_SPACE = {"kp": (0.1, 10.0, True), "kd": (1e-3, 0.5, True), "k_out": (10.0, 1e5, True),
              "k_int": (1e2, 1e7, True)}
#: The learning metrics a traced neuro-fuzzy run adds to its batch or study row.
LEARNING_COLUMNS = ("t_h", "pd_share", "reaching_fraction", "guard_x_c", "proj_sigma",
                    "proj_c", "proj_f")


def _learning_row(res: Result) -> dict[str, Any]:
    lm = learning_metrics(res)
    return {k: lm.get(k, math.nan) for k in LEARNING_COLUMNS}


#: Gains tuned for the way a car runs them (issue 19): ``abslab tune --sensing production
#: --actuator valves --w-switch 0.05 --controllers pid neurofuzzy --trials 40 --train
#: stop-100-burckhardt-dry-asphalt stop-20-mf-ice-sharp stop-20-burckhardt-snow
#: mujump-high-low-realistic --holdout stop-20-mf-dry-sharp stop-100-burckhardt-wet-asphalt
#: stop-20-ice-peaked mujump-low-high-realistic --holdout-draws 10`` (seed 0), 2026-12-16,
#: on ideal hardware.  They were the presets ``*_production`` until issue 36 and are kept as
#: ``pid_valve_tuned`` and ``neurofuzzy_valve_tuned``: on production hardware (solenoid
#: response, the 5 ms ECU) they lock on 3-4 of 27 standard roads (docs/production.md).
_VALVE_TUNED_PID = {"kp": 4.327, "kd": 0.002523, "k_out": 104.0, "k_int": 9293.0}
_VALVE_TUNED_NF = {"kp": 5.615, "kd": 0.002439, "k_out": 14.99, "k_int": 28197.0}
#: The production designs (issue 36): the quarter car's gains (and, for the paper's scheme,
#: its learning law unchanged) inside the production layers of
#: :mod:`abslab.core.controllers.supervisor`, at their defaults.
_PRODUCTION_LAYERS: dict[str, dict[str, Any]] = {"production": {}}
#: The paper's learning law at the ECU's 5 ms: its gain α lowered from the quarter car's 10
#: to 1 (each step moves θ by α Ts sgn(·), ten times the paper's 0.5 ms step at the same α;
#: on the 27 standard tests on production hardware α = 10 locked on 9 of them, α = 1 on 1,
#: and its geometric-mean ratio to the ideal fell from 1.20 to 1.14; docs/production.md).
PRODUCTION_ALPHA = 1.0
#: The production designs tuned with equal budgets on production hardware (issue 36):
#: ``abslab tune --controllers pid_production neurofuzzy_production rule_based_adaptive
#: --trials 200 --seed 0 --train stop-100-burckhardt-dry-asphalt stop-20-mf-ice-sharp
#: stop-100-compact-snow mujump-high-low-realistic rough-c-100-burckhardt-wet-asphalt
#: stop-20-burckhardt-snow --holdout stop-20-mf-wet-tarmac stop-100-ice-peaked
#: mujump-low-high-realistic --holdout-draws 4 --sensing production --reference estimated
#: --actuator valves --hardware production --w-switch 0.05`` (2026-12-25; docs/production.md
#: reports them on the training tests, the other standard tests and the held-out roads
#: apart).  They keep ``v_off = 2`` m/s, the layers' default when they were tuned.
#: ``rule_based_adaptive`` was then the adaptive cycle's preset name; its tuned preset is
#: ``rule_based_tuned`` (the adaptive cycle is now ``rule_based``'s default).
_TUNED_PID = {"kind": "pid", "kp": 2.481, "kd": 0.01593, "k_out": 1242.0, "k_int": 74910.0,
              "production": {"lock_margin": 0.2101, "dump_rate": 47.33, "jump_rate": 3.345,
                             "slip_filter_hz": 109.9, "v_off": 2.0}}
_TUNED_NF = {"kind": "neurofuzzy", "kp": 0.1349, "kd": 0.00227, "k_out": 8009.0,
             "k_int": 141800.0,
             "production": {"lock_margin": 0.2527, "dump_rate": 9.847, "jump_rate": 3.875,
                            "slip_filter_hz": 296.0, "v_off": 2.0},
             "network": {"learning": {"alpha": 0.1535}}}

register(ControllerEntry("pid", PIDConfig, _build_pid, presets={
    "quarter_car": {"pid": {"kind": "pid", **_QC_GAINS},
                    "pid_valve_tuned": {"kind": "pid", **_VALVE_TUNED_PID},
                    "pid_production": {"kind": "pid", **_QC_GAINS, **_PRODUCTION_LAYERS},
                    "pid_production_tuned": _TUNED_PID},
    "inteco": {"pid": {"kind": "pid"}},
}, tuning=_PID_SPACE))
# nf_smooth: the boundary layer sat(τc/φ) in place of sgn(τc) in the learning law (Slotine &
# Li, Applied Nonlinear Control, 1991, sec. 7.3), with φ chosen per plant by the sweep of
# scripts/smooth_tradeoff.py: on the paper run φ = 0.005 N m cuts the command's reversals
# from 277/s to 10/s at the same slip IAE (0.02132 vs 0.02130); on the quarter car φ = 1 N m
# cuts them from 134/s to 1.8/s and the IAE from 0.047 to 0.033 (docs/chattering.md).
register(ControllerEntry("neurofuzzy", NeuroFuzzyConfig, _build_nf, tuning=_PID_SPACE | {
    "network.learning.alpha": (0.1, 100.0, True)}, metrics=_learning_row, presets={
    "quarter_car": {
        "neurofuzzy": {"kind": "neurofuzzy", **_QC_GAINS,
                       "network": {"learning": {"alpha": 10.0}}},
        "nf_smooth": {"kind": "neurofuzzy", **_QC_GAINS,
                      "network": {"learning": {"alpha": 10.0, "boundary_layer": 1.0}}},
        "nf_gradient": {"kind": "neurofuzzy", **_QC_GAINS,
                        "network": {"learning": {"variant": "gradient", "eta": 100.0}}},
        "neurofuzzy_valve_tuned": {"kind": "neurofuzzy", **_VALVE_TUNED_NF,
                                   "network": {"learning": {"alpha": 0.1425}}},
        "neurofuzzy_production": {"kind": "neurofuzzy", **_QC_GAINS, **_PRODUCTION_LAYERS,
                                  "network": {"learning": {"alpha": PRODUCTION_ALPHA}}},
        "neurofuzzy_production_tuned": _TUNED_NF,
    },
    "inteco": {
        "neurofuzzy": {"kind": "neurofuzzy"},
        "nf_smooth": {"kind": "neurofuzzy", "network": {"learning": {"boundary_layer": 0.005}}},
        "nf_gradient": {"kind": "neurofuzzy",
                        "network": {"learning": {"variant": "gradient", "eta": 100.0}}},
    },
}))

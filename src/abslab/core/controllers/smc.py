"""A Kachroo-Tomizuka sliding-mode slip controller on a nominal quarter-car model."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from abslab.core.controllers.base import CompiledController, Measurement, StepContext, register_step
from abslab.core.controllers.registry import ControllerEntry, register
from abslab.core.params import ParamModel
from abslab.errors import ConfigError

if TYPE_CHECKING:
    from abslab.core.plants.core import Plant

_NOMINAL = ("J", "r", "m", "Fz")


class SMCConfig(ParamModel):
    """Kachroo-Tomizuka sliding-mode slip control; nominal model from the plant if omitted."""

    error_prefix: ClassVar[str] = "controller"
    kind: Literal["smc"]
    J: float | None = Field(None, gt=0, description="nominal wheel inertia [kg m^2]")
    r: float | None = Field(None, gt=0, description="nominal wheel radius [m]")
    m: float | None = Field(None, gt=0, description="nominal mass [kg]")
    Fz: float | None = Field(None, gt=0, description="nominal normal load [N]")
    mu_hat: float = Field(0.5, ge=0, le=2, description="nominal adhesion coefficient [-]")
    k: float = Field(50.0, gt=0, description="reaching gain [1/s]")
    phi: float = Field(0.02, gt=0, lt=1, description="boundary-layer width in slip [-]")


class SMCSpec(NamedTuple):
    """The compiled sliding-mode controller: nominal model and gains."""

    J: float
    r: float
    m: float
    Fz: float
    mu_hat: float
    k: float
    phi: float


@register_step(SMCSpec)
def smc_step(spec: SMCSpec, m: Measurement, ctx: StepContext, sig: NDArray[np.float64],
             row: int) -> float:
    """Kachroo-Tomizuka sliding-mode slip control on a nominal quarter-car model.

    With s = λ − λd and the nominal model J ω' = r F − T, m v' = −F, F = μ̂ F̂z, imposing
    ṡ = −k sat(s/φ) gives T = (J v/r) (−k sat(s/φ)) + r F + J (1 − λ) F/(m r).
    """
    s = m.slip - m.slip_ref
    sat = min(1.0, max(-1.0, s / spec.phi))
    f = spec.mu_hat * spec.Fz
    jn, rn = spec.J, spec.r
    u = ((jn * max(m.vehicle_speed, 0.0) / rn) * (-spec.k * sat) + rn * f
         + jn * (1.0 - m.slip) * f / (spec.m * rn))
    sig[row, 0] = s
    sig[row, 1] = u
    return float(u)


class SlidingMode(CompiledController):
    """Sliding-mode slip controller in the manner of Kachroo and Tomizuka (1996).

    The equivalent control comes from a nominal quarter-car model; the switching term
    k sat(s/φ) (a boundary layer against chattering) covers the model error.  The controller
    is told the nominal model, not the plant: on the rig the "vehicle" is the road wheel, with
    equivalent mass J2/r2² (see :meth:`abslab.core.plants.IntecoRig.nominal_model`).

    Parameters
    ----------
    J, r, m, Fz
        Nominal wheel inertia [kg m²], radius [m], mass [kg] and normal load [N].
    mu_hat
        Nominal adhesion coefficient used in the equivalent control.
    k
        Reaching gain [1/s].
    phi
        Boundary-layer width in slip.
    """

    name = "smc"
    signal_names = ("s", "torque_cmd")
    step_fn = smc_step

    def __init__(self, *, J: float, r: float, m: float, Fz: float, mu_hat: float = 0.5,
                 k: float = 50.0, phi: float = 0.02):
        self.config = SMCConfig(kind="smc", J=J, r=r, m=m, Fz=Fz, mu_hat=mu_hat, k=k, phi=phi)
        c = self.config
        for name in _NOMINAL:
            if getattr(c, name) is None:
                raise ConfigError(f"controller.{name} = None: the nominal model needs it")
        self.J, self.r, self.m, self.Fz = (float(getattr(c, n)) for n in _NOMINAL)
        self.mu_hat, self.k, self.phi = c.mu_hat, c.k, c.phi

    def make_spec(self) -> SMCSpec:  # noqa: D102
        return SMCSpec(self.J, self.r, self.m, self.Fz, self.mu_hat, self.k, self.phi)

    def describe(self) -> dict[str, object]:  # noqa: D102
        return self.config.model_dump()


def _build(cfg: SMCConfig, plant: Plant) -> SlidingMode:
    given = {k: getattr(cfg, k) for k in _NOMINAL if getattr(cfg, k) is not None}
    return SlidingMode(**(plant.nominal_model() | given), mu_hat=cfg.mu_hat, k=cfg.k,
                       phi=cfg.phi)


_PRESET = {"smc": {"kind": "smc", "k": 200.0, "phi": 0.02, "mu_hat": 0.5}}
register(ControllerEntry("smc", SMCConfig, _build,
                         presets={"quarter_car": _PRESET, "inteco": _PRESET},
                         tuning={"k": (1.0, 5000.0, True), "phi": (1e-3, 0.2, True),
                                 "mu_hat": (0.1, 1.2, False)}))

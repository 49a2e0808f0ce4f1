"""Surge P / yaw PD controller of eq. (19) of the paper.

Registered as the controller ``pd``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, ClassVar, TypeGuard

import numpy as np
from pydantic import Field

import usvlab
from usvlab import Array, ClosedLoopRollout, ComponentParams, Controller, GuidanceLaw, PlantModel
from usvlab.contract.components import FusedStep

if TYPE_CHECKING:  # pragma: no cover
    from usvlab_fossen import Fossen3DOF


class PD(Controller):
    """Eq. (19), after Myre (2016), with the surge gain read in 1/s (see the documentation's conventions).

    ``tau_u = [C(nu) nu + D(nu) nu]_u + m11 K_pu (u_d - u)``: the model's
    Coriolis and surge damping are cancelled, so ``u_dot = K_pu (u_d - u)``.

    ``tau_r = m33 K_ppsi (wrap(psi_d - psi) + K_dpsi (psi_d_dot - r))``.

    ``M`` and the hydrodynamic forces are read from the bound plant.
    """

    kind: ClassVar[str] = "pd"

    class Params(ComponentParams):
        K_pu: float = Field(0.1, gt=0, description="surge proportional gain, 1/s (Table 2)")
        K_ppsi: float = Field(5.0, gt=0, description="yaw proportional gain, 1/s^2 per rad (Table 2)")
        K_dpsi: float = Field(1.0, ge=0, description="yaw derivative gain, s (Table 2)")

    params: PD.Params

    def bind(self, plant: PlantModel) -> None:
        """Read ``m11`` and ``m33`` from the plant's mass matrix."""
        super().bind(plant)
        M = plant.mass_matrix()
        p = self.params
        self._ku = float(M[0, 0]) * p.K_pu
        self._kpsi = float(M[2, 2]) * p.K_ppsi
        self._kd = p.K_dpsi

    def control(self, eta: Array, nu: Array, speed: Array, heading: Array, yaw_rate: Array) -> Array:
        """Eq. (19) for a batch of states ``(n, 3)`` and references ``(n,)``; returns ``tau`` ``(n, 3)``."""
        if nu.shape[0] == 1:  # the engine's own step: plain floats (the same arithmetic as the batch path)
            h_u = float(self.plant.hydrodynamic_forces(nu)[0, 0])
            u, r = float(nu[0, 0]), float(nu[0, 2])
            err = usvlab.wrap_angle(float(heading[0]) - float(eta[0, 2]))
            return np.array(
                [[h_u + self._ku * (float(speed[0]) - u), 0.0, self._kpsi * (err + self._kd * (float(yaw_rate[0]) - r))]]
            )
        tau = np.zeros_like(nu)
        tau[:, 0] = self.plant.hydrodynamic_forces(nu)[:, 0] + self._ku * (speed - nu[:, 0])
        heading_error = usvlab.wrap_angle(heading - eta[:, 2])
        tau[:, 2] = self._kpsi * (heading_error + self._kd * (yaw_rate - nu[:, 2]))
        return tau


@usvlab.hookimpl
def usvlab_register_controllers(register: Callable[[type[Controller]], None]) -> None:
    """Register ``pd``."""
    register(PD)


#: What the compiled kernel computes in place of the plant's own methods.
_KERNEL_METHODS = ("__init__", "mass_matrix", "hydrodynamic_forces", "actuate", "nu_dot", "eta_dot")


def _kernel_computes(plant: PlantModel) -> TypeGuard[Fossen3DOF]:
    """Whether :mod:`usvlab_pd.rollout` computes what ``plant`` computes.

    ``fossen3dof`` itself, or a subclass that only changes the defaults of the parameters (the
    published vessels of :mod:`usvlab_fossen.presets`); not one that overrides the dynamics.
    """
    from usvlab_fossen import Fossen3DOF

    cls = type(plant)
    return issubclass(cls, Fossen3DOF) and all(getattr(cls, name) is getattr(Fossen3DOF, name) for name in _KERNEL_METHODS)


@usvlab.hookimpl
def usvlab_closed_loop_rollout(plant: PlantModel, controller: Controller, integrator: str) -> ClosedLoopRollout | None:
    """The compiled rollout of :mod:`usvlab_pd.rollout` for Fossen + PD with eq. (12)'s integrator."""
    if _kernel_computes(plant) and type(controller) is PD and integrator == "semi_implicit_euler":
        from .rollout import FossenPDRollout

        return FossenPDRollout(plant, controller)
    return None


@usvlab.hookimpl
def usvlab_fused_step(plant: PlantModel, guidance: GuidanceLaw, controller: Controller, integrator: str) -> FusedStep | None:
    """The compiled step of :mod:`usvlab_pd.fused` for ``los`` + ``pd`` + ``fossen3dof`` with eq. (12)'s integrator."""
    if not (_kernel_computes(plant) and type(controller) is PD and integrator == "semi_implicit_euler"):
        return None
    try:
        from usvlab_los import LOS
        from usvlab_los.fleet import takes
    except ImportError:  # pragma: no cover - the built-in guidance is always there
        return None
    if not (takes(guidance) and isinstance(guidance, LOS)):
        return None
    from .fused import FossenPDLOSStep

    return FossenPDLOSStep(plant, guidance, controller)

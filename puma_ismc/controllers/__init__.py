"""Controllers: one protocol (:class:`Controller`), model-free laws shared by both spaces."""

from puma_ismc.controllers.base import Controller, SpaceController
from puma_ismc.controllers.computed_torque import ComputedTorque
from puma_ismc.controllers.ismc import ISMCLaw, ismc_controller
from puma_ismc.controllers.pd_gravity import PDLaw, pd_gravity_controller
from puma_ismc.controllers.switching import SWITCHING_CHOICES, switch

__all__ = [
    "SWITCHING_CHOICES",
    "ComputedTorque",
    "Controller",
    "ISMCLaw",
    "PDLaw",
    "SpaceController",
    "ismc_controller",
    "pd_gravity_controller",
    "switch",
]

"""The plant: the quadrotor of Coza et al. 2011 (Table 1), its rotors and the disturbances that hit it.

The sim is the time master; it knows nothing of controllers. Public surface: `QuadParams`,
`Disturbance`, `Payload`, `Plant`, and the mixer `rotor_speeds_sq` / `controls_from_speeds_sq`.
"""

from sim.disturbance import Disturbance, Payload
from sim.mixer import controls_from_speeds_sq, rotor_speeds_sq
from sim.params import QuadParams
from sim.plant import STATE_NAMES, Plant

__all__ = [
    "STATE_NAMES",
    "Disturbance",
    "Payload",
    "Plant",
    "QuadParams",
    "controls_from_speeds_sq",
    "rotor_speeds_sq",
]

"""System identification of the servo (thesis §3.3): excitation, PEM models, validation.

* :mod:`~bioloid.identification.signals`: PRBS, steps, chirp.
* :mod:`~bioloid.identification.velocity`: eq. 3.4 and an online velocity filter.
* :mod:`~bioloid.identification.pem`: ARX, ARMAX, OE, BJ by prediction error (MATLAB convention).
* :mod:`~bioloid.identification.validation`: fit %, residual tests, AIC/FPE order selection.
* :mod:`~bioloid.identification.data`: reading identification CSV files.
* :mod:`~bioloid.identification.experiments`: the servo experiments run through the bus.
"""

from __future__ import annotations

from bioloid.identification.pem import STRUCTURES, Orders, PolynomialModel, estimate, fit_percent
from bioloid.identification.signals import chirp, make_signal, prbs, steps
from bioloid.identification.validation import (
    OrderSelection,
    ResidualTest,
    aic,
    fpe,
    residual_test,
    select_order,
)
from bioloid.identification.velocity import (
    OnlineVelocityFilter,
    difference_velocity,
    filtered_velocity,
)

__all__ = [
    "STRUCTURES",
    "OnlineVelocityFilter",
    "OrderSelection",
    "Orders",
    "PolynomialModel",
    "ResidualTest",
    "aic",
    "chirp",
    "difference_velocity",
    "estimate",
    "filtered_velocity",
    "fit_percent",
    "fpe",
    "make_signal",
    "prbs",
    "residual_test",
    "select_order",
    "steps",
]

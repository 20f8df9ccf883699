"""``rampguard.sumo``: the operator's loop around Eclipse SUMO's microscopic traffic (optional
extra: ``pip install ./python[sumo]``, which installs ``eclipse-sumo`` and ``libsumo`` 1.28).

- ``network``: the case study's road from plain node/edge XML through netconvert (1 km,
  3 lanes by default, the on-ramp at x = 0 behind a traffic light, loops upstream for ``q_s``,
  at the ``[[sensors]]`` and at the outlet);
- ``road``: one SUMO run through libsumo: Poisson demand, the meter as a one-car-per-green light
  whose cycle is ``1/r``, the modes as driving patterns, loops aggregated per interval;
- ``cosim``: a case: the scenario's ``rampguard.ExternalPlantLoop`` around the road, its nominal
  twin (same seed, no attack), the twin check and the measured causal bound;
- ``fit``: the operator's model from ``rampguard fit`` on nominal SUMO runs;
- ``campaign``: a campaign of such cases, one process each, threshold calibrated on held-out
  nominal SUMO twins.

Commands: ``python -m rampguard.sumo run SCENARIO --out DIR``, ``python -m rampguard.sumo
campaign FILE --out DIR``, ``python -m rampguard.sumo fit SCENARIO --out DIR``.
"""

from .cosim import run_case  # noqa: F401
from .fit import fit_model  # noqa: F401

__all__ = ["run_case", "fit_model"]

"""Control-law design (thesis chapters 4, 5 and 7).

``models``    design models of the quarter car in thesis units (t, kN, m, s), measurement sets,
              Thompson's transformation, laws -> StateFeedback FMU parameters (SI)
``search``    ``stable_search``: the trust-region Newton search of every limited-state design,
              which never leaves the set of stabilising gains
``design``    ``lqr_full_state`` (Riccati), ``limited_state`` (gradient search) and the generic
              ``quadratic_index`` for any gain matrix
``sweep``     equal-workspace comparison of the laws (Fig 4.3)
``half_car``  the half car of chapter 7: uncorrelated, Pade-correlated and exact-delay designs
              of the 2x6 limited-state law, and their evaluation with the exact delay
"""

from orchestrator.control.design import (
    Design,
    limited_state,
    lqr,
    lqr_full_state,
    performance_index,
    quadratic_index,
)
from orchestrator.control.half_car import HalfCarDesign, exact_delay_design
from orchestrator.control.models import active_quarter_car, closed_loop_model, to_state_feedback
from orchestrator.control.search import Search, stable_search

__all__ = ["Design", "Search", "lqr", "lqr_full_state", "limited_state", "performance_index", "quadratic_index",
           "stable_search", "active_quarter_car", "closed_loop_model", "to_state_feedback", "HalfCarDesign",
           "exact_delay_design"]

"""Control-law design (thesis chapters 4, 5 and 7).

``laws``      the chapter-4 laws by name and the roads each is designed on (plain data)
``models``    design models of the quarter car in thesis units (t, kN, m, s), measurement sets,
              Thompson's transformation, laws -> StateFeedback FMU parameters (SI)
``search``    ``stable_search``: the trust-region Newton search of every limited-state design,
              which never leaves the set of stabilising gains
``design``    ``lqr_full_state`` (Riccati), ``limited_state`` (gradient search) and the generic
              ``quadratic_index`` for any gain matrix
``sweep``     equal-workspace comparison of the laws (Fig 4.3)
``half_car``  the half car of chapter 7: uncorrelated, Pade-correlated and exact-delay designs
              of the 2x6 limited-state law, and their evaluation with the exact delay
``requests``  a law as the design commands ask for it: options checked, designed, its summary

Import the modules themselves (``from orchestrator.control import design``): this
package imports none of them, so that importing one does not load them all.
"""

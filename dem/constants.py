"""Physical constants, defined once for the engine and everything built on it.

``STANDARD_GRAVITY_M_PER_S2`` is the acceleration of gravity every scene, model and closed
form uses unless told otherwise (a scene may set its own, e.g. none for a pressure test).
"""

STANDARD_GRAVITY_M_PER_S2 = 9.81  # m/s^2, the rounded standard value (9.80665)

"""Time steppers for u_t = f(t, u) + sigma(u) * u, with the stiff diagonal term implicit.

Every model hands the stepper a :class:`Problem`: an explicit right-hand side ``f`` and a
diagonal implicit symbol ``sigma`` (theory 7.1).  The implicit solve is then one division
per component, u_k = rhs_k / (a0 - dt c0 sigma_k).

Schemes live in one registry, :data:`SCHEMES` (``get_scheme(name)``, ``register(scheme)``),
one family per module, as in Dedalus (``dedalus/core/timesteppers.py``): each family is a
:class:`Scheme` subclass (the coefficients; ``scheme.stepper_class`` names its stepper) and a
:class:`Stepper` subclass (the step).

- :mod:`.multistep`: IMEX linear multistep schemes (:class:`IMEXScheme`,
  :class:`MultistepStepper`): ``sbdf1`` .. ``sbdf4``, ``cnab2``, ``mcnab2``, ``cnlf``; started at
  full order by Radau IIA collocation (:mod:`.startup`), with the optional
  Robert-Asselin-Williams filter for ``cnlf``;
- :mod:`.runge_kutta`: explicit Runge-Kutta schemes (:class:`RungeKuttaScheme`,
  :class:`RungeKuttaStepper`): ``rk4`` (classical, applied to the whole f + sigma u);
- :mod:`.variable_step`: variable-step IMEX BDF schemes with local error control
  (:class:`VariableStepScheme`, :class:`VariableStepStepper`): ``vsbdf1`` .. ``vsbdf4``, which
  equal ``sbdf1`` .. ``sbdf4`` at constant steps (:func:`variable_step_of`); the error norm
  and the PI controller in :mod:`.control`.

``Stepper(scheme, problem, dt, t0, u0, **options)`` builds the family's stepper; it saves and
restores an exact restart state (:meth:`Stepper.state_dict`, :meth:`Stepper.from_state`).
:func:`imaginary_axis_unstable_band` gives the part of the imaginary axis on which a scheme's
implicit part is unstable (theory 7.4; :mod:`.stability`).

A new family (IMEX Runge-Kutta, ...) is a new module with a
:class:`Scheme` subclass, a :class:`Stepper` subclass and its registered schemes, imported
below; nothing else changes.

This package imports only numpy (it runs in ParaView's Python with numpy 1.24).
"""

from .base import SCHEMES, Problem, Scheme, get_scheme, register, variable_step_of
from .multistep import IMEXScheme, MultistepStepper
from .runge_kutta import RungeKuttaScheme, RungeKuttaStepper
from .stability import imaginary_axis_unstable_band
from .startup import radau_collocation
from .stepper import Stepper
from .variable_step import VariableStepScheme, VariableStepStepper

__all__ = ["Problem", "Scheme", "SCHEMES", "register", "get_scheme", "variable_step_of",
           "Stepper", "IMEXScheme", "MultistepStepper", "RungeKuttaScheme",
           "RungeKuttaStepper", "VariableStepScheme", "VariableStepStepper",
           "imaginary_axis_unstable_band", "radau_collocation"]

# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Kinetostatics of the planar cable-driven parallel crane (numpy only).

Lessanibahri, Cardou, Caro, "Kinetostatic Analysis of a Simple Cable-Driven Parallel Crane",
IDETC 2018. Units are SI, angles in radians; conventions are in docs/model.md. The modules, one
job each:

- :mod:`.params`: the crane's parameters (:class:`CraneParams`, :func:`load_yaml`).
- :mod:`.geometry`: cable vectors (eqs. 1-3), drum and hoist, winch angles.
- :mod:`.wrench`: wrench matrix and external wrench (eqs. 4-13).
- :mod:`.consistency`: the consistency function whose roots are the equilibria for a held P, in
  scalar kernels shared by the statics, the kinematics and the workspace.
- :mod:`.roots`: crane-agnostic root finders (Brent, safeguarded Newton, secant, sampled roots).
- :mod:`.statics`: the equilibria for a held P, stable and taut, and tension margins;
  :mod:`.certified` holds its certified fast path.
- :mod:`.stiffness`: the stiffness model (eq. 16) and stability.
- :mod:`.workspace`: static workspace and the required building height (eqs. 37-55).
- :mod:`.inclination`: the parasitic inclination, by the 6th-order polynomial (eqs. 56-68) or
  exactly.
- :mod:`.kinematics`: the compensated inverse kinematics; :mod:`.path`: the same along a whole
  path in arrays; :mod:`.forward`: the forward model.

What a script needs most is importable from here; a function named as its module
(``inclination.inclination``, ``stiffness.stiffness``) stays in the module, which keeps the name.
"""

from .geometry import cable_vectors, end_effector, hoist_point, motor_angles
from .inclination import icr_roots, Inclination
from .forward import FKSolution, forward_kinematics
from .kinematics import IKSolution, inverse_kinematics
from .path import inverse_kinematics_path, PathIK
from .params import CraneParams, GRAVITY, load_yaml
from .statics import Equilibrium, equilibria, stable_equilibrium, tension_margin
from .stiffness import positive_definite, total_stiffness
from .workspace import required_height, RequiredHeight, workspace_grid
from .wrench import external_wrench, wrench_matrix

__all__ = [
    'cable_vectors', 'CraneParams', 'end_effector', 'equilibria', 'Equilibrium',
    'external_wrench', 'FKSolution', 'forward_kinematics', 'GRAVITY', 'hoist_point',
    'icr_roots', 'IKSolution', 'Inclination', 'inverse_kinematics', 'inverse_kinematics_path',
    'load_yaml', 'motor_angles', 'PathIK', 'positive_definite', 'required_height',
    'RequiredHeight', 'stable_equilibrium', 'tension_margin', 'total_stiffness',
    'workspace_grid', 'wrench_matrix',
]

"""The steady 2D plastic flow model of the J-box (``jbox continuum``; docs/continuum.md).

The study group's suggestion: the tow as a rigid-plastic material, von Mises yield
|tau| = sigma_0 (constant, or c_0 + mu_i p), the flow law with an effective viscosity fixed by
the flow, the force balance with inertia neglected, rigid plug where the stress is below yield;
incompressible, or compressible with the 1D model's rho(p).
Modules: :mod:`~plaiting.continuum.material` (the regularised law),
:mod:`~plaiting.continuum.mesh` (structured triangle meshes of the box and of the checks),
:mod:`~plaiting.continuum.problem` (a solve's inputs and its solution),
:mod:`~plaiting.continuum.quadrature` (the shape functions at the quadrature points),
:mod:`~plaiting.continuum.stokes` (the FEM solver core), :mod:`~plaiting.continuum.params`
(inputs from a scenario), :mod:`~plaiting.continuum.jbox` (the box's loads and boundaries),
:mod:`~plaiting.continuum.answers` (what it answers), :mod:`~plaiting.continuum.checks`
(closed forms), :mod:`~plaiting.continuum.output` (VTKHDF, figure),
:mod:`~plaiting.continuum.calibrate` (the yield law from the DEM's stress),
:mod:`~plaiting.continuum.compare` (a solve beside the DEM's flow),
:mod:`~plaiting.continuum.regime_map` (the map over the plant's ranges),
:mod:`~plaiting.continuum.cli` (``jbox continuum``).

Solver choices, and why:

- finite elements with scikit-fem (pure Python on numpy/scipy, light, on PyPI), Taylor-Hood
  P2/P1 on triangles: inf-sup stable, so no pressure stabilisation to tune, and the P1
  pressure gives the wall normal stress directly;
- regularised (Bercovier-Engelman) flow law lambda = mu_p + sigma_0 / (2 sqrt(|D'|^2 +
  eps^2)) rather than an augmented-Lagrangian (exact rigid zones): a single smooth problem
  per eps that any linear solver takes; the price is that "rigid" means "|D'| << eps",
  measured by the eps ladder in docs/continuum.md;
- Picard iteration (lagged viscosity, friction and density) with Anderson mixing, and
  continuation in eps from the problem's strain rate V/w down by 10 per level: Picard
  steps are each a convex quadratic problem, robust from a Newtonian start, with no
  derivative of the regularisation or the friction law; Anderson mixing halves the
  iterations of plain Picard on the box;
- walls by a penalty on the normal velocity weighted by the rigid viscosity (curved and
  straight walls alike, no rotated degrees of freedom), Coulomb friction as a lagged Robin
  term on sigma_n^+ (a wall only pushes; where sigma_n < 0 would be needed, the gap, it is
  reported, not imposed);
- direct sparse solves (SuperLU, COLAMD ordering, a relaxed pivot threshold) of the whole
  saddle-point system: 10^4 unknowns in a fraction of a second, no preconditioner to tune;
- structured meshes following the centreline (alternating diagonals: no handedness), cells
  lengthening up the inlet column where the tow moves as a plug.
"""

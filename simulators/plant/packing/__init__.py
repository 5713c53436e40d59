"""A physical sample: packings of Hertz–Mindlin spheres in the cup and their exact normal modes.

``materials`` (grain materials and presets), ``geometry`` (cup, packing specification and the
frozen packing), ``contacts`` (neighbour lists, Hertz energy), ``compress`` (FIRE and Newton
under the cap, rattler removal), ``cache`` (packings on disk), ``dynamics`` (the linearized
dynamical matrix, paper Eqs. NewtonEq-matrix), ``krylov`` (M(omega) by shift-invert Lanczos and
Gauss quadrature), ``modes`` (exact poles and residues), ``sample`` (the plant's sample).
Conventions and their reasons: docs/packing.md.
"""

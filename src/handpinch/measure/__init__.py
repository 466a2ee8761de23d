"""The converged measure: pinch ability as a property of the hand, not of its sampling grid.

For a digit and a pinch type it estimates the fraction of the digit's joint-space volume from
which the pinch can be formed with *some* configuration of the partner in the partner's
continuous joint box. The partner's grid only seeds a search for that configuration, so the
answer converges as grids are refined; the paper's measure (``handpinch.detect``) compares
grid against grid and does not. ``docs/measures.md`` gives each criterion and its limits.

Modules: ``chain`` (a digit as a batched function of its joints), ``samples`` (Sobol sample
sets), ``solve`` (batched box-constrained least squares), one module per criterion, and
``runners`` (what ``handpinch.evaluate`` calls).
"""

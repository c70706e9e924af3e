"""Continuation, generic over plants (:mod:`shimmy_ros.core.plants`).

* :mod:`.hopf`: Hopf curves in (V, p) for any numeric parameter p, by pseudo-arclength;
* :mod:`.normal_form`: the first Lyapunov coefficient of a Hopf point (finite differences);
* :mod:`.codim2`: generalised Hopf (Bautin), Hopf-Hopf and zero-Hopf points on the curves;
* :mod:`.chart`: the (V, p) stability chart (regions by mode family) and its figure;
* :mod:`.friction`: what a dry-friction gear's stability is when the smoothing is removed.
"""

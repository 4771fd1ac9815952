r"""Closed-form results for the scalar delay equation and the paper's primary models.

Everything here is exact (up to the evaluation of special functions) and serves as an independent
check of the numerical spectrum and of the stability charts.

* **Lambert W roots** of the scalar retarded equation :math:`x'(t) = a x(t) + b x(t-\tau)`, whose
  characteristic equation :math:`s = a + b e^{-s\tau}` has exactly the roots

  .. math:: s_k = a + W_k(b\tau e^{-a\tau})/\tau, \qquad k \in \mathbb{Z},

  (Corless et al. 1996; Asl & Ulsoy 2003).  For real coefficients the branch :math:`W_0` gives the
  rightmost root (Shinozaki & Mori 2006) and the real parts decrease with the branch distance
  from the principal pair.
* **Hayes' theorem** (Hayes 1950; Bellman & Cooke 1963, Thm. 13.8 — the theorem the paper cites as
  [1] in the proof of Proposition 2): with :math:`p = a\tau`, :math:`q = b\tau` (eq. (13):
  :math:`p e^z - z e^z + q = 0`, :math:`z = s\tau`) all roots have negative real parts iff
  :math:`p < 1` and :math:`p < -q < \sqrt{\xi^2 + p^2}`, :math:`\xi = p\tan\xi`,
  :math:`\xi\in(0,\pi)` (:math:`\xi = \pi/2` for :math:`p = 0`).
* **The primary models** (7)/(14), :math:`\dot x_1(t) + k x_1(t-\tau_0) = \dots`, have the
  characteristic equation (12)/(17) :math:`\lambda + k e^{-\lambda\tau_0} = 0`, i.e. the scalar case
  :math:`a = 0`, :math:`b = -k`.  They are stable iff :math:`0 < k\tau_0 < \pi/2`
  (Proposition 2) and one more complex pair crosses into the right half-plane at each
  :math:`k\tau_0 = \pi/2 + 2\pi m`, :math:`m = 0, 1, \dots`, with frequency :math:`\omega = k`.
* **Crossing curves of a delayed loop** :math:`1 + k G_1(s) e^{-s\tau} = 0` (closed loop of
  :math:`L(s) = k G_1(s) e^{-s\tau}` with negative unit feedback): a root :math:`s = i\omega`
  requires

  .. math:: |k| = 1/|G_1(i\omega)|, \qquad
            \omega\tau = \arg\bigl(-k\,G_1(i\omega)\bigr) + 2\pi m,

  (for :math:`k > 0`: :math:`\omega\tau = \arg(-G_1(i\omega)) + 2\pi m`; note that this is *minus*
  :math:`\arg(-1/G_1(i\omega))`, because :math:`e^{-i\omega\tau} = -1/(k G_1(i\omega))` fixes
  :math:`-\omega\tau`).  The crossing direction does not depend on :math:`\tau` or :math:`m`
  (Cooke & van den Driessche 1986): by implicit differentiation of
  :math:`F(s,\tau) = 1 + k G_1(s) e^{-s\tau}`,

  .. math:: \frac{d\lambda}{d\tau} = \frac{-i\omega}{\tau - G_1'(i\omega)/G_1(i\omega)}, \qquad
            \operatorname{sign}\operatorname{Re}\frac{d\lambda}{d\tau}
            = \operatorname{sign}\operatorname{Im}\frac{G_1'(i\omega)}{G_1(i\omega)}
            = -\operatorname{sign}\frac{d|G_1(i\omega)|}{d\omega},

  so a crossing is destabilising (the pair moves right as :math:`\tau` grows) exactly where the
  loop magnitude :math:`|G_1(i\omega)|` decreases with :math:`\omega`.  With respect to the gain,
  :math:`d\lambda/dk = k^{-1}/(\tau - G_1'/G_1)`, so
  :math:`\operatorname{sign}\operatorname{Re}\,d\lambda/dk = \operatorname{sign}(k)\,
  \operatorname{sign}(\tau - \tfrac{d}{d\omega}\arg G_1(i\omega))`.

Conventions: roots are returned rightmost first (descending real part; of a conjugate pair the
member with positive imaginary part first); conjugate pairs of real-coefficient problems are exact
conjugates and real roots have an exactly zero imaginary part.
"""
from __future__ import annotations

from ._lambert import (
    lambertw_branch_pairs, lambertw_roots, lambertw_roots_mp, scalar_critical_delays,
    scalar_unstable_count)
from ._hayes import hayes_boundary, hayes_crossing_curves, hayes_region, hayes_stable, hayes_xi
from ._primary import (
    mp_numeric, primary_critical_delays, primary_critical_gains, primary_critical_products,
    primary_roots, primary_stable, primary_unstable_count)
from ._loop import (
    Crossing, CrossingCurve, loop_crossing_curves, loop_crossing_delays, loop_crossing_frequencies,
    loop_crossing_gains, loop_static_gain, loop_unstable_count)
from ._loop import _as_rational  # noqa: F401  (charts._closed_form uses it)

__all__ = [
    "lambertw_roots", "lambertw_roots_mp", "lambertw_branch_pairs",
    "scalar_unstable_count", "scalar_critical_delays",
    "hayes_xi", "hayes_stable", "hayes_boundary", "hayes_region", "hayes_crossing_curves",
    "primary_roots", "primary_stable", "primary_critical_products", "primary_critical_gains",
    "primary_critical_delays", "primary_unstable_count",
    "CrossingCurve", "Crossing", "loop_crossing_frequencies", "loop_crossing_curves",
    "loop_crossing_delays", "loop_crossing_gains", "loop_static_gain", "loop_unstable_count",
]

"""The result of a certified count: an ``int`` with its diagnostics."""
from __future__ import annotations


import numpy as np

from .._json import jsonable

__all__ = ["RootCount"]

_ATTRS = ("on_boundary", "boundary_points", "certified", "method", "n_evaluations", "n_float",
          "radius", "re_min", "center", "delta", "complete", "bound", "message", "elapsed")


class RootCount(int):
    """Certified number of characteristic roots in a region (an ``int``), with diagnostics.

    Parameters
    ----------
    value : int
        The count.
    **attrs
        The attributes below, by name (unknown names raise ``TypeError``).

    Attributes
    ----------
    on_boundary : int
        Number of roots (with multiplicity) found within rounding of the boundary: in the band
        |Re s - re_min| <= delta for :func:`count_roots`, in the annulus |(|s - c| - radius)| <=
        delta for :func:`count_in_disk`.  They are *not* included in the integer value.
    boundary_points : complex ndarray
        Approximate locations where the contour could not be certified (conjugates included).
    certified : bool
        True when the integer value and ``on_boundary`` are both proven.
    method : str
        ``"float"`` (every segment certified by the floating pass with proven error bounds),
        ``"float+ball"`` (some segments needed ball arithmetic), ``"ball"`` (ball arithmetic
        only), ``"bound"`` (the root bound alone excludes every root), ``"exact"`` (trivial
        system), ``"budget"`` (the budget ran out: not certified).
    n_evaluations : int
        Ball-arithmetic segment evaluations used.
    n_float : int
        Floating-point segment evaluations (with proven error bounds) used.
    radius : float
        Half-height H of the rectangle (count_roots) or the disk radius (count_in_disk).
    re_min : float or None
        The abscissa g of the count (None for a disk count).
    delta : float
        Half-width of the boundary band (0 when nothing lay on the contour).
    complete : bool
        True when the contour provably encloses every root with Re s >= re_min (False only if a
        user ``radius`` smaller than the root bound was given).
    bound : float
        The proven root modulus bound for Re s >= re_min.
    center : complex or None
        Centre of the disk (count_in_disk only).
    message : str
        Why a count is not certified, or notes on boundary handling.
    elapsed : float
        Wall time of the call, seconds.

    Examples
    --------
    >>> import delaystab as ds
    >>> c = ds.count_roots(ds.LinearDDE([[0.0]], [(1.0, [[-2.0]])]), 0.0)
    >>> int(c), c.certified, c.on_boundary
    (2, True, 0)
    """

    def __new__(cls, value: int, **attrs):
        obj = super().__new__(cls, int(value))
        obj.on_boundary = int(attrs.pop("on_boundary", 0))
        obj.boundary_points = np.asarray(attrs.pop("boundary_points", np.zeros(0, complex)), dtype=complex)
        obj.certified = bool(attrs.pop("certified", True))
        obj.method = str(attrs.pop("method", "ball"))
        obj.n_evaluations = int(attrs.pop("n_evaluations", 0))
        obj.n_float = int(attrs.pop("n_float", 0))
        obj.radius = float(attrs.pop("radius", float("nan")))
        re_min = attrs.pop("re_min", None)
        obj.re_min = None if re_min is None else float(re_min)
        center = attrs.pop("center", None)
        obj.center = None if center is None else complex(center)
        obj.delta = float(attrs.pop("delta", 0.0))
        obj.complete = bool(attrs.pop("complete", True))
        obj.bound = float(attrs.pop("bound", float("nan")))
        obj.message = str(attrs.pop("message", ""))
        obj.elapsed = float(attrs.pop("elapsed", 0.0))
        if attrs:
            raise TypeError(f"unknown RootCount attributes {sorted(attrs)}")
        return obj

    @property
    def count(self) -> int:
        """The certified count as a plain int."""
        return int(self)

    def __repr__(self) -> str:
        where = (f"Re s > {self.re_min:g}" if self.re_min is not None
                 else f"|s - ({self.center:g})| < {self.radius:g}")
        extra = ""
        if self.on_boundary or self.boundary_points.size:
            pts = ", ".join(f"{z:.6g}" for z in self.boundary_points[:4])
            extra = f", on_boundary={self.on_boundary} (delta={self.delta:.2g}; near {pts})"
        cert = "certified" if self.certified else "NOT certified"
        return (f"RootCount({int(self)} roots with {where}{extra}, {cert}, method={self.method!r}, "
                f"{self.n_evaluations} ball evaluations)")

    __str__ = __repr__

    def to_dict(self) -> dict:
        """Plain JSON-able data (:func:`delaystab._json.jsonable`: NaN -> None, inf -> "inf")."""
        return jsonable({"count": int(self), **{k: getattr(self, k) for k in _ATTRS}})

    def __reduce__(self):
        attrs = {k: getattr(self, k) for k in _ATTRS}
        return (_rebuild_rootcount, (int(self), attrs))


def _rebuild_rootcount(value, attrs):
    return RootCount(value, **attrs)

"""Margins and the other numbers of the stability report that can be undefined.

At some operating points a number of the report does not exist: a loop with no gain
crossover has no phase margin, an unstable loop has no margins at all, a norm of an unstable
system is infinite, a scan that never meets the stability edge only bounds the value. Such a
number is a :class:`Value`: a finite number, or no number with the reason and, when the
number is known to exceed a bound, that bound (∞ if it is unbounded). The rules of the
verdicts for them are :meth:`Value.at_least` and :meth:`Value.at_most` (docs/analysis.md,
"Undefined values").

In ``report.json`` (:func:`json_ready`) a Value under the key ``k`` is two keys: ``k``, the
number or ``null``, and ``k_reason``, ``null`` or the reason (``infinite: …`` or
``above 10000: …`` when the number is known to exceed a bound); both are always there, so a
reader finds the same keys at every operating point, and the file has no ``NaN`` or
``Infinity``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: A closed loop whose spectral radius is above 1 − MARGINAL_RADIUS is not asymptotically
#: stable: a pole on or outside the unit circle, "on" to python-control's own tolerance
#: (``control.norm`` takes a pole within ``numpy.isclose`` of |z| = 1 as on it), a time
#: constant above 10⁵ samples (dimensionless).
MARGINAL_RADIUS = 1e-5

#: Largest loop gain k the gain-margin scans try (dimensionless, 80 dB).
GAIN_SCAN_LIMIT = 1e4


@dataclass(frozen=True)
class Value:
    """A number of the report that may be undefined.

    Attributes
    ----------
    number : float or None
        The finite number, or None when it is undefined.
    reason : str or None
        Why ``number`` is None (None when it is defined).
    above : float or None
        For an undefined number known to be larger than a bound: the bound (``math.inf``
        when the quantity is unbounded, e.g. the norm of an unstable system); None when
        nothing is known (e.g. the phase margin of an unstable loop). Same unit as
        ``number``.
    """

    number: float | None = None
    reason: str | None = None
    above: float | None = None

    def __post_init__(self):
        if self.number is None:
            if not self.reason:
                raise ValueError("an undefined value needs its reason")
        elif not math.isfinite(self.number) or self.reason is not None or self.above is not None:
            raise ValueError(f"a defined value is one finite number, got {self!r}")
        object.__setattr__(self, "number", None if self.number is None else float(self.number))

    @classmethod
    def of(cls, number: float, reason: str) -> Value:
        """``number`` if finite; +∞ as unbounded, NaN or −∞ as undefined, with ``reason``.

        Parameters
        ----------
        number : float
            A computed number (any unit).
        reason : str
            What a non-finite ``number`` means at this point.
        """
        number = float(number)
        if math.isfinite(number):
            return cls(number)
        if number == math.inf:
            return cls.unbounded(reason)
        return cls.none(reason)

    @classmethod
    def none(cls, reason: str) -> Value:
        """An undefined number about which nothing else is known (shown ``none``).

        Parameters
        ----------
        reason : str
            Why it is undefined.
        """
        return cls(None, reason)

    @classmethod
    def unbounded(cls, reason: str) -> Value:
        """An infinite number (shown ``∞``).

        Parameters
        ----------
        reason : str
            Why it is infinite.
        """
        return cls(None, reason, math.inf)

    @classmethod
    def beyond(cls, bound: float, reason: str) -> Value:
        """An undefined number known to exceed ``bound`` (shown ``> bound``).

        Parameters
        ----------
        bound : float
            The finite bound (the quantity's unit).
        reason : str
            How the bound was found (e.g. the end of a scan).
        """
        return cls(None, reason, float(bound))

    @property
    def defined(self) -> bool:
        """Whether there is a number."""
        return self.number is not None

    @property
    def rank(self) -> float:
        """Order for "the worst of several" against a lower limit: an undefined number
        first (−∞), then the numbers, then a bound (its value, ∞ if unbounded)."""
        if self.number is not None:
            return self.number
        return -math.inf if self.above is None else self.above

    def at_least(self, minimum: float) -> bool:
        """The rule of a criterion ``value ≥ minimum``: a number is compared; a number known
        to exceed a bound passes if the bound does (∞ always passes); an undefined number
        fails.

        Parameters
        ----------
        minimum : float
            The criterion's limit (the quantity's unit).
        """
        return self.rank >= minimum

    def at_most(self, maximum: float) -> bool:
        """The rule of a criterion ``value ≤ maximum``: only a number can pass.

        Parameters
        ----------
        maximum : float
            The criterion's limit (the quantity's unit).
        """
        return self.number is not None and self.number <= maximum

    def scaled(self, factor: float) -> Value:
        """The value times ``factor`` (a change of unit or sign), reason kept.

        Parameters
        ----------
        factor : float
            Nonzero; negative only for a number or an undefined value (a bound would become
            an upper bound).
        """
        if self.number is not None:
            return Value(self.number * factor)
        if self.above is None:
            return self
        if not factor > 0:
            raise ValueError("a lower bound scaled by a factor <= 0 is no longer a lower bound")
        return Value(None, self.reason, self.above * factor)

    @property
    def json_reason(self) -> str | None:
        """The ``…_reason`` of ``report.json``: None for a number, else the reason, after
        ``infinite: `` or ``above <bound>: `` when the number is known to exceed a bound."""
        if self.number is not None or self.above is None:
            return self.reason
        if math.isinf(self.above):
            return f"infinite: {self.reason}"
        return f"above {self.above:g}: {self.reason}"

    def text(self, spec: str = "g", unit: str = "", reason: bool = True) -> str:
        """The value as printed: ``47.2°``; ``∞``, ``> 80.0 dB`` or ``none``, followed by
        `` (reason)`` unless ``reason`` is false.

        Parameters
        ----------
        spec : str
            Format specification of the number and of a bound (``".1f"``).
        unit : str
            Appended to the number and to a bound (with its own leading space if one is
            wanted: ``" dB"``, ``"°"``).
        reason : bool
            Append the reason of an undefined value.
        """
        if self.number is not None:
            return f"{self.number:{spec}}{unit}"
        if self.above is None:
            shown = "none"
        elif math.isinf(self.above):
            shown = "∞"
        else:
            shown = f"> {self.above:{spec}}{unit}"
        return f"{shown} ({self.reason})" if reason else shown


def worst(values) -> Value:
    """The worst of several values against a lower limit (:attr:`Value.rank`): the first
    undefined one if any, else the smallest.

    Parameters
    ----------
    values : iterable of Value
        At least one.
    """
    return min(values, key=lambda v: v.rank)


def json_ready(obj):
    """``obj`` with every :class:`Value` ``k: v`` of a dict written as ``k: v.number`` and
    ``k_reason: v.json_reason``; numpy arrays and scalars as lists and Python numbers.

    Parameters
    ----------
    obj : dict, list, tuple or scalar
        The report's data, Values only as values of dicts.

    Raises
    ------
    TypeError
        A Value outside a dict (it would have no key for its reason).
    """
    if isinstance(obj, dict):
        out = {}
        for key, value in obj.items():
            if isinstance(value, Value):
                out[key] = value.number
                out[f"{key}_reason"] = value.json_reason
            else:
                out[key] = json_ready(value)
        return out
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, Value):
        raise TypeError(f"a Value outside a dict has no key for its reason: {obj!r}")
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


# -- stability and margins -----------------------------------------------------------------

def instability(radius: float) -> str | None:
    """Why a discrete closed loop of spectral radius ``radius`` is not asymptotically
    stable, or None if it is (ρ < 1 − :data:`MARGINAL_RADIUS`).

    Parameters
    ----------
    radius : float
        Spectral radius of the closed-loop transition matrix (dimensionless).
    """
    if radius < 1.0 - MARGINAL_RADIUS:
        return None
    if radius > 1.0 + MARGINAL_RADIUS:
        return f"closed loop unstable, ρ = {radius:.4f} > 1"
    return f"closed loop on the stability boundary, a pole at |z| = 1 to within {MARGINAL_RADIUS:g}"


def undefined_margins(reason: str) -> dict:
    """The loop-at-a-time margins of a loop that has none (an unstable loop), every one
    undefined with ``reason``: the keys of :func:`quadcosim.analysis.esspc_loops.analyse_loop`'s
    margins.

    Parameters
    ----------
    reason : str
        Why (e.g. :func:`instability`'s text).
    """
    none = Value.none(reason)
    return {"gain_margin_upper": none, "gain_margin_upper_db": none, "gain_margin_lower": none,
            "phase_margin_deg": none, "gain_crossover_rad_s": none, "stability_margin": none}


def gain_margin_values(lower: float, upper: float,
                       k_max: float = GAIN_SCAN_LIMIT) -> tuple[Value, Value, Value]:
    """The gain-margin interval of :func:`quadcosim.analysis.esspc_loops.stable_gain_interval`
    as Values.

    Parameters
    ----------
    lower, upper : float
        The stable loop gains nearest to the edges below and above 1 (dimensionless);
        ``upper = inf`` when the scan found no edge up to ``k_max``.
    k_max : float
        The end of the scan (dimensionless).

    Returns
    -------
    upper, upper_db, lower : Value
        The upper margin as a factor and in dB, the lower as a factor (0: any reduction is
        tolerated). An upper edge beyond the scan is ``> k_max`` (``> 20 log10 k_max`` dB):
        the loops analysed here are strictly proper, so a finite upper margin always exists,
        but the scan only shows that it is larger.
    """
    lower_value = Value(float(lower))
    if math.isfinite(upper):
        return Value(float(upper)), Value(20.0 * math.log10(upper)), lower_value
    db = 20.0 * math.log10(k_max)
    reason = f"stable for every loop gain up to {k_max:g} ({db:.0f} dB), the end of the scan"
    return Value.beyond(k_max, reason), Value.beyond(db, reason), lower_value


def phase_margin(L, points: int = 4000, lowest: float = 1e-4) -> tuple[float, float]:
    """(PM in degrees, crossover in rad/s) of a discrete loop; NaN without a crossover.

    Parameters
    ----------
    L : control.StateSpace
        The discrete loop transfer (dt = T).
    points : int
        Points of the logarithmic frequency grid.
    lowest : float
        Lowest frequency of the grid (rad/s); the highest is the Nyquist frequency π/T.

    Notes
    -----
    The smallest angle between L and −1 over the gain crossovers |L(e^{jωT})| = 1, found on
    the grid and refined by bisection (``control.stability_margins`` can place a discrete
    crossover where |L| is 4 % off 1 for the loops as closed, and its frequency-grid
    fallback misses the low crossovers of the E-SSPC loops at low thrust; tested).
    """
    T = L.dt

    def value(w: float) -> complex:
        return complex(L(np.exp(1j * w * T)))

    grid = np.geomspace(lowest, math.pi / T, points)
    excess = np.array([abs(value(w)) - 1.0 for w in grid])
    best = (math.nan, math.nan)
    for i in np.nonzero(np.sign(excess[:-1]) != np.sign(excess[1:]))[0]:
        lo, hi = grid[i], grid[i + 1]
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            if np.sign(abs(value(mid)) - 1.0) == np.sign(excess[i]):
                lo = mid
            else:
                hi = mid
        w = math.sqrt(lo * hi)
        margin = math.degrees(abs(np.angle(-value(w))))
        if not margin >= best[0]:
            best = (margin, w)
    return best


def phase_margin_values(L, points: int = 4000, lowest: float = 1e-4) -> tuple[Value, Value]:
    """:func:`phase_margin` as (PM in degrees, gain crossover in rad/s) Values.

    Without a gain crossover on the grid the rule is the small-gain one: |L| < 1 at every
    frequency up to π/T gives an infinite phase margin (no phase lag can bring L to −1);
    |L| > 1 at every frequency gives none (nothing measures the phase lag the loop
    tolerates). The crossover frequency is then undefined.

    Parameters
    ----------
    L : control.StateSpace
        The discrete loop transfer.
    points : int
        Points of the frequency grid.
    lowest : float
        Lowest frequency of the grid (rad/s).
    """
    pm, w = phase_margin(L, points, lowest)
    if math.isfinite(pm):
        return Value(pm), Value(w)
    if abs(complex(L(-1.0))) < 1.0:
        reason = "no gain crossover, |L| < 1 at every frequency up to π/T"
        return Value.unbounded(reason), Value.none(reason)
    reason = "no gain crossover, |L| > 1 at every frequency up to π/T"
    return Value.none(reason), Value.none(reason)


__all__ = ["GAIN_SCAN_LIMIT", "MARGINAL_RADIUS", "Value", "gain_margin_values", "instability",
           "json_ready", "phase_margin", "phase_margin_values", "undefined_margins", "worst"]

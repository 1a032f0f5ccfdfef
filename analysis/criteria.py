"""The criteria of the stability report's verdicts and the form of one verdict.

Classical single-loop robustness rules of thumb, shared by the paper's loops
(:mod:`.report`) and the enhanced mode's (:mod:`.enhanced`). A margin that is undefined at
the operating point is judged by :meth:`.margins.Value.at_least` / ``at_most``: an unstable
loop fails, a bound or ∞ passes a lower limit it exceeds, ``none`` fails (docs/analysis.md,
"Undefined values").
"""

from __future__ import annotations

MIN_GAIN_MARGIN_DB = 6.0
MIN_PHASE_MARGIN_DEG = 30.0
MAX_SENSITIVITY_PEAK = 2.0
MIN_STEP_SAFETY_FACTOR = 2.0
MIN_TIME_SCALE_SEPARATION = 5.0


def verdict(name: str, passed: bool, criterion: str, value: str) -> dict:
    """One row of the report's verdict table.

    Parameters
    ----------
    name : str
        The loop (or property) judged.
    passed : bool
        Whether it meets ``criterion``.
    criterion, value : str
        The rule and the measured value, as printed.
    """
    return {"loop": name, "verdict": "PASS" if passed else "FAIL", "criterion": criterion,
            "value": value}


__all__ = ["MAX_SENSITIVITY_PEAK", "MIN_GAIN_MARGIN_DB", "MIN_PHASE_MARGIN_DEG",
           "MIN_STEP_SAFETY_FACTOR", "MIN_TIME_SCALE_SEPARATION", "verdict"]

"""Periods of discrete systems counted in steps of a faster clock."""


def steps_per_period(period: float, step: float, name: str) -> int:
    """``period`` (s) as a whole number (>= 1) of ``step`` (s); raises
    ValueError naming ``name`` when it is not one."""
    ratio = period / step
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(f"{name} {period} s is not a whole number of {step} s steps")
    return int(round(ratio))

"""Success rates of studies: the 95 % Wilson score interval, and a rate as the notebooks print it."""

from __future__ import annotations

import math

from .errors import ConfigError

__all__ = ["wilson_interval", "rate_text"]


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Parameters
    ----------
    successes : int
        Number of successes.
    n : int
        Number of trials (> 0).
    z : float, optional
        Normal quantile (default: 95 %).

    Returns
    -------
    (float, float)
        Lower and upper bound of the interval (always containing ``successes / n``).

    Raises
    ------
    ConfigError
        ``n <= 0`` or ``successes`` outside ``0 .. n``.
    """
    if n <= 0:
        raise ConfigError(f"need at least one run for an interval, got n = {n!r}")
    if not 0 <= successes <= n:
        raise ConfigError(f"successes must be between 0 and n = {n}, got {successes!r}")
    p = successes / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # exactly 0 at 0/n and 1 at n/n (rounding would leave 1e-17 there and exclude the rate)
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def rate_text(successes: int, n: int) -> str:
    """A success rate as reported in the tables: ``k/n = r % [lo, hi]`` (95 % Wilson, in %).

    Parameters
    ----------
    successes : int
        Runs that reached the goal.
    n : int
        Runs (> 0).

    Returns
    -------
    str
    """
    lo, hi = wilson_interval(successes, n)
    return f"{successes}/{n} = {100 * successes / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"

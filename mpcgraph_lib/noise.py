"""Actuator noise of the noisy runs: additive white thrust noise at a given SNR, then saturation (spec 3.6).

In a noisy run the applied force is ``sat(F_cmd + w, +-saturation)`` with white Gaussian ``w``
whose power is the measured signal power of ``F_cmd`` divided by the SNR (MATLAB
``awgn(..., 'measured')``), unknown to the MPC.  Forces in N.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import ConfigError

if TYPE_CHECKING:
    from .scenarios import Scenario

__all__ = ["ActuatorNoise", "NOISE_POWER", "MAX_SNR_DB"]

#: Largest SNR magnitude in dB (:class:`ActuatorNoise`): 10^30 either way is noise-free or
#: pure noise for any thrust, and far from float overflow (10^308).
MAX_SNR_DB = 300.0

#: How the noise power is measured: over the commanded vector (``awgn`` on the vector of all
#: thrusters) or thruster by thruster (``awgn`` on each thruster's command).
NOISE_POWER = ("pooled", "per-thruster")


@dataclass(frozen=True)
class ActuatorNoise:
    """Additive white thrust noise at a given SNR, then saturation (spec 3.6).

    The noise power is the *measured* power of the command divided by the SNR, as MATLAB's
    ``awgn(F, snr, 'measured')``; the paper's noise model is not stated beyond "SNR = 1", so
    its readings are settings (notebook 08 compares them).

    Attributes
    ----------
    snr : float
        Signal-to-noise ratio (linear power ratio, or dB if ``snr_db``).
    saturation : float
        Applied forces are clipped to ``[-saturation, saturation]`` N.
    snr_db : bool
        Read ``snr`` in dB (MATLAB ``awgn`` convention): 0 dB is an SNR of 1, negative values
        mean more noise than signal; at most :data:`MAX_SNR_DB` in magnitude.
    power : str
        ``"pooled"``: one noise power for all thrusters, ``mean(F_cmd^2) / SNR`` (N^2);
        ``"per-thruster"``: thruster ``j`` gets ``F_cmd[j]^2 / SNR``.
    hold : int
        The unit-variance draw is held for this many control intervals (1: white noise at the
        sampling rate); its scale follows the measured command power at every step.
    """

    snr: float
    saturation: float = 25.0
    snr_db: bool = False
    power: str = "pooled"
    hold: int = 1

    def __post_init__(self) -> None:
        for name in ("snr", "saturation"):
            value = getattr(self, name)
            try:
                number = float(value)
            except (TypeError, ValueError):
                number = math.nan
            if isinstance(value, bool) or not math.isfinite(number):
                raise ConfigError(f"{name} must be a finite number, got {value!r}", arguments=(name,))
            object.__setattr__(self, name, number)
        if not self.snr_db and self.snr <= 0:
            raise ConfigError(
                f"snr must be a positive number (linear power ratio), got {self.snr!r}", arguments=("snr",)
            )
        if self.snr_db and abs(self.snr) > MAX_SNR_DB:
            raise ConfigError(
                f"snr in dB must lie in [-{MAX_SNR_DB:g}, {MAX_SNR_DB:g}] (beyond, 10^(snr/10) is no usable "
                f"power ratio), got {self.snr!r}",
                arguments=("snr",),
            )
        if self.saturation <= 0:
            raise ConfigError(f"saturation must be a positive number of newtons, got {self.saturation!r}")
        if self.power not in NOISE_POWER:
            raise ConfigError(f"power must be one of {', '.join(NOISE_POWER)}, got {self.power!r}")
        if isinstance(self.hold, bool) or not isinstance(self.hold, (int, np.integer)) or self.hold < 1:
            raise ConfigError(f"hold must be a positive whole number of control intervals, got {self.hold!r}")
        object.__setattr__(self, "hold", int(self.hold))

    @classmethod
    def for_scenario(cls, scenario: Scenario, snr: float, snr_db: bool = False) -> ActuatorNoise:
        """The noise of a scenario's noisy runs: its saturation and noise model at a given SNR.

        Parameters
        ----------
        scenario : Scenario
            Gives ``saturation`` (N), ``noise_power`` and ``noise_hold``.
        snr : float
            Signal-to-noise ratio (linear, or dB with ``snr_db``).
        snr_db : bool, optional
            Read ``snr`` in dB.

        Returns
        -------
        ActuatorNoise
        """
        return cls(snr, scenario.saturation, snr_db=snr_db, power=scenario.noise_power, hold=scenario.noise_hold)

    @property
    def snr_linear(self) -> float:
        """The SNR as a linear power ratio."""
        return 10 ** (self.snr / 10) if self.snr_db else float(self.snr)

    def sigma(self, F_cmd: np.ndarray) -> np.ndarray:
        """Standard deviation of the noise on each thruster in N.

        Parameters
        ----------
        F_cmd : (m,) array
            Commanded thruster forces in N.

        Returns
        -------
        (m,) ndarray
            ``sqrt(mean(F_cmd^2) / SNR)`` on every thruster (pooled) or ``|F_cmd| / sqrt(SNR)``
            (per thruster), in N.
        """
        F_cmd = np.asarray(F_cmd, dtype=float)
        power = F_cmd**2 if self.power == "per-thruster" else np.full(F_cmd.shape, np.mean(F_cmd**2))
        return np.sqrt(power / self.snr_linear)

    def apply(self, F_cmd: np.ndarray, rng: np.random.Generator, z: np.ndarray | None = None) -> np.ndarray:
        """Applied forces ``sat(F_cmd + sigma(F_cmd) z)`` with ``z ~ N(0, I)``.

        Parameters
        ----------
        F_cmd : (m,) array
            Commanded thruster forces in N.
        rng : numpy.random.Generator
            Source of the noise (drawn from when ``z`` is not given).
        z : (m,) array, optional
            A unit-variance draw to use instead of a fresh one (a held draw).

        Returns
        -------
        (m,) ndarray
            Applied forces in N, within ``[-saturation, saturation]``.
        """
        F_cmd = np.asarray(F_cmd, dtype=float)
        if z is None:
            z = rng.standard_normal(F_cmd.shape)
        snr = self.snr_linear
        if self.power == "per-thruster":
            sigma: Any = np.sqrt(F_cmd**2 / snr)
        else:  # one pooled power: the same arithmetic as sigma(), without its array of copies
            sigma = math.sqrt(float(np.mean(F_cmd**2)) / snr)
        return np.minimum(np.maximum(F_cmd + sigma * z, -self.saturation), self.saturation)

    def process(self, rng: np.random.Generator) -> Callable[[np.ndarray], np.ndarray]:
        """The noise of one run: a function from the command to the applied forces, step by step.

        A fresh unit draw every :attr:`hold` calls (with ``hold = 1`` the same draws as calling
        :meth:`apply` at every step).

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of the noise (seeded per run).

        Returns
        -------
        callable
            ``F_applied = f(F_cmd)``, forces in N.
        """
        k, z = 0, None

        def step(F_cmd: np.ndarray) -> np.ndarray:
            nonlocal k, z
            if k % self.hold == 0:
                z = rng.standard_normal(np.shape(F_cmd))
            k += 1
            return self.apply(F_cmd, rng, z)

        return step

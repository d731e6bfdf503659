"""Converter and sensor non-idealities: uniform quantization, saturation and Gaussian noise (§7)."""

from __future__ import annotations

import logging

import numpy as np

__all__ = ["Quantizer", "saturate", "NoiseSource"]

logger = logging.getLogger(__name__)

_clip = np.core.umath.clip  # the bare ufunc: np.clip's Python wrapper costs more than the clipping


class Quantizer:
    """Mid-tread uniform quantizer of a ``bits``-bit converter spanning ``[-half_range, half_range)``.

    Parameters
    ----------
    bits : int or None
        Resolution [bit]; None makes the quantizer the identity.
    half_range : float
        Half of the converter range (physical unit of the signal, e.g. m or N).

    Notes
    -----
    The step is ``lsb = 2 half_range / 2**bits`` (16 bits over ±0.5 mm: 15.26 nm; over ±0.2 N: 6.10e-6 N).
    Codes are ``round(x / lsb)`` clipped to ``[-2**(bits-1), 2**(bits-1) - 1]``, so inside the range the error
    is within ±lsb/2 and outside it the converter clips.

    Examples
    --------
    >>> q = Quantizer(16, 5e-4)
    >>> round(q.lsb * 1e9, 2)
    15.26
    >>> float(q(np.array([1.0]))[0]) == (2**15 - 1) * q.lsb
    True
    """

    def __init__(self, bits: int | None, half_range: float):
        self.bits = bits
        self.half_range = float(half_range)
        if bits is None:
            self.lsb = 0.0
        else:
            self.lsb = 2.0 * self.half_range / 2.0**bits
            self._inv = 1.0 / self.lsb
            self._lo = -(2.0 ** (bits - 1))
            self._hi = 2.0 ** (bits - 1) - 1.0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if self.bits is None:
            return x
        codes = np.multiply(x, self._inv)
        np.rint(codes, out=codes)
        _clip(codes, self._lo, self._hi, out=codes)
        codes *= self.lsb
        return codes


def saturate(x: np.ndarray, limit: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Clip ``x`` to ``[-limit, limit]``; returns ``(clipped, saturated_flags)``; ``limit=None`` clips nothing.

    Examples
    --------
    >>> y, flags = saturate(np.array([-0.3, 0.1, 0.25]), 0.2)
    >>> y.tolist(), flags.tolist()
    ([-0.2, 0.1, 0.2], [True, False, True])
    """
    if limit is None:
        return x, np.zeros(x.shape, dtype=bool)
    y = _clip(x, -limit, limit)
    return y, y != x


class NoiseSource:
    """Gaussian white noise ``σ·N(0, 1)`` for ``n`` channels, drawn from a generator in blocks of rows.

    Drawing ``block`` samples at once makes a sample cheap; the sequence is the generator's
    ``standard_normal((block, n))`` stream read row by row, so it is reproducible from the generator's state.
    ``sigma = 0`` returns zeros and draws nothing.
    """

    def __init__(self, rng: np.random.Generator, sigma: float, n: int, block: int = 256):
        self.rng = rng
        self.sigma = float(sigma)
        self.n = int(n)
        self.block = int(block)
        self._zeros = np.zeros(self.n)
        self._buf = np.empty((0, self.n))
        self._i = 0

    def sample(self) -> np.ndarray:
        """One noise vector (n,); read-only view, do not modify."""
        if self.sigma == 0.0:
            return self._zeros
        if self._i >= self._buf.shape[0]:
            self._buf = self.sigma * self.rng.standard_normal((self.block, self.n))
            self._i = 0
        row = self._buf[self._i]
        self._i += 1
        return row

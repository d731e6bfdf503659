"""Converter and sensor non-idealities: uniform quantization, saturation and Gaussian noise (§7).

:meth:`Quantizer.kernel_state` and :meth:`NoiseSource.kernel_state` expose what a compiled loop needs to do the
same work outside Python (``activemirror.studies.engine.fast_loop``); :meth:`NoiseSource.take` hands it the
buffered noise rows in the order :meth:`NoiseSource.sample` would have returned them.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

__all__ = ["Quantizer", "QuantizerState", "saturate", "NoiseSource", "NoiseState"]

logger = logging.getLogger(__name__)

_clip = np.core.umath.clip  # the bare ufunc: np.clip's Python wrapper costs more than the clipping


@dataclass(frozen=True)
class QuantizerState:
    """The constants of :meth:`Quantizer.__call__`: ``y = clip(rint(x / lsb), lowest, highest) · lsb``.

    Attributes
    ----------
    enabled : bool
        False for the identity quantizer (``bits`` None); the other fields are then zero.
    inverse_lsb : float
        ``1 / lsb`` [1/unit of the signal].
    lowest_code, highest_code : float
        ``-2**(bits-1)`` and ``2**(bits-1) - 1``.
    lsb : float
        Step [unit of the signal].
    """

    enabled: bool
    inverse_lsb: float
    lowest_code: float
    highest_code: float
    lsb: float

    def as_array(self) -> np.ndarray:
        """``[enabled, inverse_lsb, lowest_code, highest_code, lsb]`` as float64 (5,)."""
        return np.array([float(self.enabled), self.inverse_lsb, self.lowest_code, self.highest_code, self.lsb])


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

    def kernel_state(self) -> QuantizerState:
        """The constants of the quantization, for a compiled loop (:class:`QuantizerState`).

        Examples
        --------
        >>> s = Quantizer(4, 1.0).kernel_state()
        >>> s.enabled, s.inverse_lsb, s.lowest_code, s.highest_code, s.lsb
        (True, 8.0, -8.0, 7.0, 0.125)
        >>> Quantizer(None, 1.0).kernel_state().as_array().tolist()
        [0.0, 0.0, 0.0, 0.0, 0.0]
        """
        if self.bits is None:
            return QuantizerState(False, 0.0, 0.0, 0.0, 0.0)
        return QuantizerState(True, self._inv, self._lo, self._hi, self.lsb)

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


@dataclass(frozen=True)
class NoiseState:
    """The block of noise rows a :class:`NoiseSource` has drawn, and the next row :meth:`NoiseSource.sample` returns.

    Attributes
    ----------
    rows : (block, n) ndarray
        The current block, already scaled by σ (read-only view; empty before the first draw and for σ = 0).
    next_row : int
        Index of the row the next ``sample()`` returns; ``rows.shape[0] - next_row`` rows are left before the
        source draws a new block from its generator.
    """

    rows: np.ndarray
    next_row: int

    @property
    def remaining(self) -> int:
        """Rows left in the block."""
        return self.rows.shape[0] - self.next_row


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

    def kernel_state(self) -> NoiseState:
        """The drawn block and the read position (:class:`NoiseState`); the rows are a read-only view."""
        rows = self._buf.view()
        rows.flags.writeable = False
        return NoiseState(rows, self._i)

    def take(self, count: int) -> np.ndarray:
        """The next ``count`` rows (count, n) of the drawn block, as ``count`` calls of :meth:`sample` return them.

        Draws nothing: ``count`` must not exceed :attr:`NoiseState.remaining` (a read-only view is returned).

        Raises
        ------
        ValueError
            If fewer than ``count`` rows are left in the block.

        Examples
        --------
        >>> a, b = NoiseSource(np.random.default_rng(0), 2.0, 3), NoiseSource(np.random.default_rng(0), 2.0, 3)
        >>> first = a.sample()
        >>> rows = [a.sample() for _ in range(4)]
        >>> _ = b.sample()
        >>> bool(np.array_equal(b.take(4), rows)), b.kernel_state().next_row
        (True, 5)
        """
        count = int(count)
        if count < 0 or count > self._buf.shape[0] - self._i:
            raise ValueError(f"take({count}): {self._buf.shape[0] - self._i} rows are left in the drawn block")
        rows = self._buf[self._i:self._i + count]
        rows.flags.writeable = False
        self._i += count
        return rows

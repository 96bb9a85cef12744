"""Exceptions raised by the estimation core."""

from __future__ import annotations

from typing import Any


class FilterDiverged(RuntimeError):
    """The filter produced a non-physical state and cannot continue.

    Raised when the state or the covariance contains NaN/inf, when the covariance
    loses positive semi-definiteness beyond round-off, when the innovation covariance
    is not positive definite, or when the model's step raises (e.g. a Newton failure
    of the implicit integrator).

    Parameters
    ----------
    reason : str
        What went wrong, without the location.
    step : int or None
        Time-step index ``k`` at which the failure was detected.
    time : float or None, s
        ``t = k dt`` (known to the driver only, which receives ``dt``).
    block : int or None
        Index of the independent sub-filter (blade) when several run together.

    Attributes
    ----------
    reason, step, time, block
        As given.
    """

    def __init__(
        self,
        reason: str,
        step: int | None = None,
        time: float | None = None,
        block: int | None = None,
    ) -> None:
        self.reason = reason
        self.step = step
        self.time = time
        self.block = block
        super().__init__(self._message())

    def __reduce__(self) -> tuple[Any, tuple[str, int | None, float | None, int | None]]:
        # picklable with its fields (a worker process raises it in the parent)
        return type(self), (self.reason, self.step, self.time, self.block)

    def _message(self) -> str:
        where = []
        if self.block is not None:
            where.append(f"block {self.block}")
        if self.step is not None:
            where.append(f"step {self.step}")
        if self.time is not None:
            where.append(f"t = {self.time:.6g} s")
        loc = " at " + ", ".join(where) if where else ""
        return f"filter diverged{loc}: {self.reason}"

    def located(self, *, time: float | None = None, block: int | None = None) -> FilterDiverged:
        """A copy of this error with the time and/or block filled in."""
        return FilterDiverged(
            self.reason,
            self.step,
            self.time if time is None else time,
            self.block if block is None else block,
        )

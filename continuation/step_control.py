"""The step size of a continuation run, shared by equilibria, curves of special points and
periodic orbits: a failed corrector or a tangent that turned too far shrinks the step and the
step is retried; an accepted step grows or shrinks it from the Newton effort and the angle."""
from __future__ import annotations

from .options import Steps


class StepControl:
    """ds of one run, and the count of rejected steps (for the run's diagnostics)."""

    def __init__(self, opts: Steps) -> None:
        self.opts = opts
        self.ds: float = opts.ds
        self.rejected = 0

    def at_minimum(self) -> bool:
        return self.ds <= self.opts.ds_min * (1 + 1e-12)

    def retry_after_failure(self) -> bool:
        """Shrink after a failed corrector; False when the step was already the smallest,
        where the run ends (label MX)."""
        self.rejected += 1
        if self.at_minimum():
            return False
        self._shrink()
        return True

    def too_sharp(self, angle: float) -> bool:
        """Reject (and shrink) a step whose tangent turned more than max_angle, unless the
        step is already the smallest."""
        if angle > self.opts.max_angle and self.ds > self.opts.ds_min:
            self.rejected += 1
            self._shrink()
            return True
        return False

    def accept(self, iterations: int, refreshed: int, angle: float) -> None:
        """The step after an accepted one. Chord iterations cost one f each, a Jacobian
        refresh 2n: grow while the chord converges within the target, shrink when it needs
        more or had to be refreshed; aim at half the largest accepted angle."""
        opts = self.opts
        if iterations <= opts.newton_target_iter and not refreshed:
            factor = opts.ds_growth
        else:
            factor = min(1.0, opts.newton_target_iter / iterations)
        if angle > 0:
            factor = min(factor, 0.5 * opts.max_angle / angle)
        factor = min(max(factor, opts.ds_shrink), opts.ds_growth)
        self.ds = min(max(self.ds * factor, opts.ds_min), opts.ds_max)

    def _shrink(self) -> None:
        self.ds = max(self.ds * self.opts.ds_shrink, self.opts.ds_min)

"""The online safety controller of the perforation paper (Sec. II-E): the detected risk level
switches the master-slave motion and the force feedback.

    level 0: motion on,  feedback off
    level 1: motion on,  feedback on   (the operator is alerted by feeling the force)
    level 2: motion off, feedback off  (the slave stops executing the master's motion)

"Motion off" holds the slave where it was when the stop began: the slave follows the master's
position but not beyond that point, so withdrawal always passes and the operator can back out.

Latching (``latch_withdraw_mm``): the paper's system "terminated the motion once Risk Level 2 was
reached". A per-sample classifier can flicker back to a lower level while the instrument rests in
the stretched film (no motion, no impedance excitation), and every flicker would let the slave
jump to the master's (advanced) position. With a latch, the stop holds from the first level-2
sample until the master has withdrawn ``latch_withdraw_mm`` behind the hold point; ``None``
switches motion on again as soon as the level drops (the slave then catches up with the master).
"""

from __future__ import annotations

from pipelines.families.perforation.online_detector import OnlineRiskDetector

LEVEL_ACTIONS: dict[int, tuple[bool, bool]] = {0: (True, False), 1: (True, True), 2: (False, False)}


class SafetyController:
    """Wraps a detector for ``datasets.perforation.simulator.run_session`` (the ``Gate`` protocol)."""

    def __init__(self, detector: OnlineRiskDetector, latch_withdraw_mm: float | None = 1.0) -> None:
        self.detector = detector
        self.latch_withdraw_mm = latch_withdraw_mm
        self.reset_state()

    def reset_state(self) -> None:
        self.level, self.latched = 0, False
        self.hold_mm: float | None = None
        self._last_target: float | None = None

    def reset(self) -> None:
        self.detector.reset()
        self.reset_state()

    @property
    def motion_on(self) -> bool:
        return LEVEL_ACTIONS[self.level][0] and not self.latched

    @property
    def feedback_on(self) -> bool:
        return LEVEL_ACTIONS[self.level][1]

    def update(self, force_N: float, depth_mm: float) -> int:
        self.level = int(self.detector.update(force_N, depth_mm))
        if self.level == 2 and self.latch_withdraw_mm is not None:
            self.latched = True
        return self.level

    def gate(self, master_mm: float) -> float:
        """The slave's position target (mm) for the master's position under the current level."""
        if self._last_target is None:
            self._last_target = master_mm
        if self.latched or not LEVEL_ACTIONS[self.level][0]:
            if self.hold_mm is None:
                self.hold_mm = self._last_target
            target = min(master_mm, self.hold_mm)
            if self.latched and master_mm <= self.hold_mm - float(self.latch_withdraw_mm):
                self.latched = False
        else:
            self.hold_mm = None
            target = master_mm
        self._last_target = target
        return target

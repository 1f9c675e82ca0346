"""The online safety controller of the perforation paper (Sec. II-E): the detected risk level
switches the master-slave motion and the force feedback.

    level 0: motion on,  feedback off
    level 1: motion on,  feedback on   (the operator is alerted by feeling the force)
    level 2: motion off, feedback off  (the slave stops executing the master's motion)

"Motion off" drops the master's advancing increments (towards the membrane) and passes withdrawal,
so the operator can always back out; dropped increments are not replayed when motion comes back
on (a clutch), so the slave never jumps.
"""

from __future__ import annotations

from models.online_risk_detector import OnlineRiskDetector

LEVEL_ACTIONS: dict[int, tuple[bool, bool]] = {0: (True, False), 1: (True, True), 2: (False, False)}


class SafetyController:
    """Wraps a detector for ``datasets.perforation.simulator.run_session`` (the ``Gate`` protocol)."""

    def __init__(self, detector: OnlineRiskDetector) -> None:
        self.detector = detector
        self.level = 0
        self.blocked_mm = 0.0

    def reset(self) -> None:
        self.detector.reset()
        self.level, self.blocked_mm = 0, 0.0

    @property
    def motion_on(self) -> bool:
        return LEVEL_ACTIONS[self.level][0]

    @property
    def feedback_on(self) -> bool:
        return LEVEL_ACTIONS[self.level][1]

    def update(self, force_N: float, depth_mm: float) -> int:
        self.level = int(self.detector.update(force_N, depth_mm))
        return self.level

    def gate(self, increment_mm: float) -> float:
        """The master's increment as the slave executes it under the current level."""
        if self.motion_on or increment_mm <= 0.0:
            return increment_mm
        self.blocked_mm += increment_mm
        return 0.0

"""A user's controller for the ball walker, validated through `--policy`: the papers' LQR
stance law, but the touchdown replayed from the plan instead of re-planned each step.

At every impact step the swing leg lands at the touchdown pose the IK reaches from the plan's
x0 with the plan's pre-impact swing velocity qc- (Zheng and Yamane's walker without the
Section V reset, which re-plans theta_c and qc- from the measured state). Built from the
testbed's parts on the nominal model (``policies.BallWalkerLQR`` with the reset off); only the
observation reaches it.

    ballwalk rollout ball-walker --policy scripts/my_ball_walker_controller.py:Policy --steps 10
    ballwalk validate --walker ball-walker --policy scripts/my_ball_walker_controller.py:Policy
"""

from __future__ import annotations

from ballwalk_sim.policies import BallWalkerLQR


class Policy(BallWalkerLQR):
    """LQR stance law (eq. (3)) + the plan's touchdown (no reset)."""

    def __init__(self) -> None:
        super().__init__({"reset": False})

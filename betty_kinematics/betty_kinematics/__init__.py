"""Betty's arm kinematics: DH forward kinematics, closed-form IK, trajectory timing.

    import betty_kinematics as bk
    p = bk.fk(q, arm='right')              # (..., 3) rad -> (..., 3) m, frame torso
    J = bk.jacobian(q, arm='right')        # (..., 3, 3)
    r = bk.ik(p, arm='right', q_prev=q0)   # IkResult: r.q, r.ok, r.reason, r.solutions

See README.md for the derivation and the failure reasons. Nothing here imports rclpy.
"""
from betty_kinematics.kinematics import BRANCHES  # noqa: F401
from betty_kinematics.kinematics import ArmChain  # noqa: F401
from betty_kinematics.kinematics import IkReason  # noqa: F401
from betty_kinematics.kinematics import IkResult  # noqa: F401
from betty_kinematics.kinematics import chain  # noqa: F401
from betty_kinematics.kinematics import dh_transforms  # noqa: F401
from betty_kinematics.kinematics import elbow_position  # noqa: F401
from betty_kinematics.kinematics import fk  # noqa: F401
from betty_kinematics.kinematics import ik  # noqa: F401
from betty_kinematics.kinematics import jacobian  # noqa: F401

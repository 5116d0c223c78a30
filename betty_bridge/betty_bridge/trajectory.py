"""The checks every command passes before it reaches the link. Pure: no rclpy.

They live in betty_description.commands, the one implementation the bridge and the twin
share (checks, reject / clamp policy, retiming, jump tolerance, sampling); this module keeps
the names the bridge uses importable from here. Nothing leaves the bridge that is NaN, inf,
outside the joint limits of betty.yaml or faster than the servo model's max speed.
"""
from betty_description.commands import POLICIES  # noqa: F401
from betty_description.commands import SPEED_SLACK  # noqa: F401
from betty_description.commands import Checked  # noqa: F401
from betty_description.commands import InvalidCommand  # noqa: F401
from betty_description.commands import Trajectory  # noqa: F401
from betty_description.commands import check_joint_command  # noqa: F401
from betty_description.commands import check_trajectory  # noqa: F401

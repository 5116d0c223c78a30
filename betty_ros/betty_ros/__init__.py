"""rclpy plumbing shared by Betty's node files (never imported by a pure module)."""

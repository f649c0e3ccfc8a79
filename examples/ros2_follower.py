"""A ROS 2 node that follows a TurtleBot-2 with deeptrack's learned follower (not run in CI).

    pip install -e /path/to/deeptrack        # into the Python ROS 2 uses
    python examples/ros2_follower.py --ros-args -p model:=models/follower.pt -p standoff:=1.5

Subscribes to the camera (sensor_msgs/Image, rgb8 or bgr8) and to odometry (nav_msgs/Odometry,
for the velocity the robot drove), publishes geometry_msgs/Twist on cmd_vel at the camera's
rate. Everything but the ROS plumbing is `deeptrack_cli.Follower`, which the test suite runs
on plain frames; ROS is not installable on the project's machines, so this file is an example.
"""

from __future__ import annotations

import numpy as np
import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Image

from deeptrack_cli import Follower


class FollowerNode(Node):
    def __init__(self) -> None:
        super().__init__("deeptrack_follower")
        model = self.declare_parameter("model", "models/follower.pt").value
        standoff = self.declare_parameter("standoff", 0.0).value  # 0: keep the distance first seen
        self.follower = Follower.load(model, standoff=standoff or None)
        self.own_velocity = (0.0, 0.0)
        self.publisher = self.create_publisher(Twist, "cmd_vel", 1)
        self.create_subscription(Odometry, "odom", self.on_odometry, 10)
        self.create_subscription(Image, "camera/rgb/image_raw", self.on_image, 1)

    def on_odometry(self, message: Odometry) -> None:
        twist = message.twist.twist
        self.own_velocity = (twist.linear.x, twist.angular.z)

    def on_image(self, message: Image) -> None:
        frame = np.frombuffer(message.data, dtype=np.uint8).reshape(message.height, message.width, -1)[:, :, :3]
        if message.encoding == "bgr8":
            frame = frame[:, :, ::-1]
        stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
        v, w = self.follower.act(frame, stamp, self.own_velocity)
        command = Twist()
        command.linear.x, command.angular.z = float(v), float(w)
        self.publisher.publish(command)


def main() -> None:
    rclpy.init()
    node = FollowerNode()
    try:
        rclpy.spin(node)
    finally:
        node.publisher.publish(Twist())  # stop
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()

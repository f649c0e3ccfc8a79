"""A ROS 2 node that follows a TurtleBot-2 with deeptrack's learned follower (not run in CI).

    pip install -e /path/to/deeptrack        # into the Python ROS 2 uses
    python examples/ros2_follower.py --ros-args -p model:=models/follower.pt -p standoff:=1.5

Subscribes to the camera (sensor_msgs/Image, rgb8, bgr8, rgba8 or bgra8, rows padded to any
``step``) and to odometry (nav_msgs/Odometry, for the velocity the robot drove), publishes
geometry_msgs/Twist on cmd_vel at the camera's rate. A stamp that repeats is the same frame
(skipped); one that goes back is a recording played in a loop starting over (the follower is
reset). Everything but the ROS plumbing is `deeptrack_cli.Follower` and `deeptrack_cli.robot`,
which the test suite runs on plain buffers; ROS is not installable on the project's machines,
so this file is an example.
"""

from __future__ import annotations

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Image

from deeptrack_cli import Follower
from deeptrack_cli.robot import StreamClock, rgb_frame


class FollowerNode(Node):
    def __init__(self) -> None:
        super().__init__("deeptrack_follower")
        model = self.declare_parameter("model", "models/follower.pt").value
        standoff = self.declare_parameter("standoff", 0.0).value  # 0: keep the distance first seen
        self.follower = Follower.load(model, standoff=standoff or None)
        self.own_velocity = (0.0, 0.0)
        self.clock = StreamClock()
        self.publisher = self.create_publisher(Twist, "cmd_vel", 1)
        self.create_subscription(Odometry, "odom", self.on_odometry, 10)
        self.create_subscription(Image, "camera/rgb/image_raw", self.on_image, 1)

    def on_odometry(self, message: Odometry) -> None:
        twist = message.twist.twist
        self.own_velocity = (twist.linear.x, twist.angular.z)

    def on_image(self, message: Image) -> None:
        stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
        kind = self.clock.check(stamp)
        if kind == "repeat":
            return
        if kind == "restart":
            self.get_logger().info("camera time went back (a replayed recording?): following from a new start")
            self.follower.reset()
        try:
            frame = rgb_frame(bytes(message.data), message.height, message.width, message.step, message.encoding)
            v, w = self.follower.act(frame, stamp, self.own_velocity)
        except ValueError as err:  # a frame or odometry the follower refuses: stop, and say why
            self.get_logger().warning(str(err))
            v, w = 0.0, 0.0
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

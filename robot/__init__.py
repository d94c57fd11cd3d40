"""The robot: drive-base interface, odometry, and the PyBullet simulation of a
Kobuki-class base with a Kinect depth camera. Knows nothing of nav or tracking."""

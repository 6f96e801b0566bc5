# The robot and its motor schemas, section 2.2 (calibrated: docs/calibration.md)
# maximum step per time step [u]
max_step: 1.0
# virtual collision and "infinite" repulsion within radius + safety_margin [u]
safety_margin: 0.1
# a virtual collision is counted within radius + collision_distance of an obstacle's centre [u];
# null = the safety margin, as in the same lab's code; the calibration chose null (D28)
collision_distance: null
# AVOID-STATIC-OBSTACLE's sphere of influence beyond the margin [u]
sphere_of_influence: 4.0
# the goal is reached within this distance [u]
goal_radius: 1.0
# obstacles whose surface is within this range are sensed (Obstacle-Density) [u]
sensor_range: 5.0
# obstacles sensed at once that count as density 1
density_norm: 5.0

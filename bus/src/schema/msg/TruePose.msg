# The robot's true pose in the maze frame (topic `true_pose`; simulated sources only).
builtin_interfaces/Time stamp
uint64 seq
uint32 episode
# Position in the maze frame, m: x = 0 on the stem's centre line, y = 0 at the start wall.
float64 x
float64 y
# Heading, rad, counter-clockwise from +x.
float64 theta

# Pose estimate from wheel encoders (topic `odometry`).
builtin_interfaces/Time stamp
uint64 seq
uint32 episode
# Position in the odometry frame, m (reset at each episode start).
float64 x
float64 y
# Heading, rad, counter-clockwise from the start heading.
float64 theta
# Forward speed, m/s.
float64 v
# Turn rate, rad/s.
float64 omega

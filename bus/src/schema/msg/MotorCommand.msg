# A wheel command from the executor (topic `motor`).
builtin_interfaces/Time stamp
uint64 seq
uint32 episode
# Behavior actually running (index).
uint32 behavior
# Bit k set when behavior k was feasible at this frame.
uint32 feasible_mask
# This frame was an event at which a behavior was (re)chosen.
bool decision
# Wheel speeds, m/s.
float32 left
float32 right

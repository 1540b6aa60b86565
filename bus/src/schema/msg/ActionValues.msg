# The policy's answer to an event (topic `actions`).
builtin_interfaces/Time stamp
uint64 seq
uint32 episode
# The chosen behavior (index).
uint32 action
# Advantage value per behavior.
float32[] values

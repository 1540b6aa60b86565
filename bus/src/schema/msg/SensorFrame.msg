# One sensor frame of an engram source (topic `sensors`).
builtin_interfaces/Time stamp
# Frame number, counting from 0 over the whole session.
uint64 seq
# Episode this frame belongs to, counting from 0.
uint32 episode
# Sensor values; in the T-maze: ir_left_front, ir_left_rear, ir_right_front, ir_right_rear, light.
float32[] values

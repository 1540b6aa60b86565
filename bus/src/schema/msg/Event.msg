# ARAVQ's output for one sensor frame (topic `events`).
builtin_interfaces/Time stamp
uint64 seq
uint32 episode
# Index of the winning model vector, -1 when there is none.
int32 winner
# Number of model vectors after this frame.
uint32 model_count
# The winner changed at this frame.
bool is_event
# The input buffer was stable at this frame.
bool stable
# A model vector was allocated at this frame.
bool allocated
# The winning model vector (empty when there is no winner).
float32[] model_vector

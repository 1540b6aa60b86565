# Episode boundaries and rewards (topic `episode`).
uint8 KIND_START=0
uint8 KIND_END=1
uint8 KIND_REWARD=2
uint8 OUTCOME_NONE=0
uint8 OUTCOME_CORRECT=1
uint8 OUTCOME_WRONG=2
uint8 OUTCOME_TIMEOUT=3
uint8 OUTCOME_ABORTED=4
builtin_interfaces/Time stamp
uint64 seq
uint32 episode
uint8 kind
uint8 outcome
# 1 when the cue (lamp) was on, 0 when off, 4294967295 when unknown.
uint32 cue
float32 reward
# Frames in the episode so far.
uint32 frames

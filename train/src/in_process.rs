//! The lockstep pipeline in one process (placeholder; being written).

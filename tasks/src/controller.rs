//! [`Controller`] and [`FeasibilityFilter`]: how a task's behaviors run. The executor node
//! drives a [`Controller`] frame by frame; the policy host runs the task's
//! [`FeasibilityFilter`] over the same frames, so the mask a learner sees at an event is the
//! mask the controller decides with at that frame.

/// The odometry pose of a frame, in the episode's start frame (forward at start = +x).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OdometryPose {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading change since the start, rad.
    pub theta: f64,
}

/// What the controller does this frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelCommand {
    /// Left wheel speed, m/s.
    pub left: f64,
    /// Right wheel speed, m/s.
    pub right: f64,
    /// The behavior running (action index).
    pub behavior: u32,
    /// Bit k set when behavior k is feasible now.
    pub feasible: u32,
}

/// Which behaviors can run, from the frames seen this episode. Pure: fed one frame at a time,
/// emptied at each episode start.
pub trait FeasibilityFilter: Send + std::fmt::Debug {
    /// Forgets the frames seen: the robot was carried back to the start.
    fn reset(&mut self);
    /// Takes a frame's sensor values (the whole frame, in the source's layout).
    fn observe(&mut self, sensors: &[f32]);
    /// The feasibility mask now: bit k set when behavior k can run.
    fn mask(&self) -> u32;
}

/// Runs a task's behaviors: fed each frame's sensors and odometry, told the action values at
/// each event, it gives the wheel speeds. Pure: no bus, no clock.
pub trait Controller: Send + std::fmt::Debug {
    /// Resets to the start of an episode (the default behavior, odometry from 0).
    fn begin_episode(&mut self);
    /// Takes this frame's sensor values (the whole frame) and odometry pose.
    fn observe(&mut self, sensors: &[f32], pose: OdometryPose);
    /// At an event: starts the best feasible behavior by `values` (unless the running one
    /// completes first); returns the behavior now running.
    fn decide(&mut self, values: &[f32]) -> u32;
    /// The wheel command for this frame.
    fn command(&mut self) -> WheelCommand;
    /// The feasibility mask now.
    fn feasible(&self) -> u32;
    /// The behavior running.
    fn behavior(&self) -> u32;
    /// A copy of this controller in its current state (the in-process runner forks stages).
    fn boxed_clone(&self) -> Box<dyn Controller>;
}

impl Clone for Box<dyn Controller> {
    fn clone(&self) -> Self {
        self.boxed_clone()
    }
}

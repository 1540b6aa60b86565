//! The safe Rust side of a learner: the [`Learner`] trait a plugin author implements.

/// What the host tells a learner when it creates it: the shape of the problem.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnerSpec {
    /// Number of actions (behaviors); action values are this long. At most 32 (mask bits).
    pub n_actions: usize,
    /// Number of event categories (ARAVQ model vectors) an observation's `category` can take.
    pub n_categories: usize,
    /// Length of an observation's `vector` (the model-vector dimension).
    pub vector_len: usize,
    /// Seed for every random choice the learner makes (initialisation, ties).
    pub seed: u64,
}

/// One observation: an ARAVQ event. Learners choose their encoding (one-hot of `category`, or
/// `vector`) in their own configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation<'a> {
    /// Index of the winning model vector, `0..n_categories`.
    pub category: u32,
    /// The winning model vector itself, `vector_len` values.
    pub vector: &'a [f32],
}

/// One step of an episode, as the learner learns from it.
///
/// Step t: the learner saw `observation` (with `feasible` the actions possible there), the
/// action `action` was taken, `reward` followed (r_{t+1}), and `terminal` says whether the
/// episode ended with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition<'a> {
    /// Observation o_t.
    pub observation: Observation<'a>,
    /// Bit k set when action k was feasible at o_t.
    pub feasible: u32,
    /// Action a_t actually executed.
    pub action: u32,
    /// Reward r_{t+1} that followed a_t.
    pub reward: f32,
    /// The episode ended after this step.
    pub terminal: bool,
}

/// A call the learner contract refuses, the same for every learner: the checks a learner makes
/// on the host's arguments before it steps (the built-ins keep it as a variant of their error).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum StepError {
    /// An observation's category is not below `n_categories`.
    #[error("observation category {got} out of range: n_categories is {n_categories}")]
    Category {
        /// The category given.
        got: u32,
        /// The spec's number of categories.
        n_categories: usize,
    },
    /// The values slice has the wrong length.
    #[error("values slice has {got} entries, expected n_actions {expected}")]
    ValuesLen {
        /// The spec's number of actions.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// The executed action is not below `n_actions`.
    #[error("action {got} out of range: n_actions is {n_actions}")]
    Action {
        /// The action given.
        got: u32,
        /// The spec's number of actions.
        n_actions: usize,
    },
    /// The feasibility mask has no bit set below `n_actions`.
    #[error("feasible mask {mask:#b} has no feasible action among n_actions {n_actions}")]
    NoFeasibleAction {
        /// The mask given.
        mask: u32,
        /// The spec's number of actions.
        n_actions: usize,
    },
    /// A step came after a terminal step without `begin_episode` in between.
    #[error("step after a terminal step: call begin_episode first")]
    AfterTerminal,
}

/// The error of a [`Learner`] method: any error type — the learner's own `thiserror` enum, or a
/// `String` (`Err("bad config".into())`, or `?` on a `Result<_, String>`). Crossing the C ABI it
/// becomes its message followed by its causes ([`error_message`]).
pub type LearnerError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// `error`'s message and the messages of its causes, joined by `: ` (each cause once: a message
/// that already quotes its source does not repeat it).
pub fn error_message(error: &(dyn std::error::Error + 'static)) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        let c = cause.to_string();
        if !text.contains(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
        source = cause.source();
    }
    text
}

/// A learner: a recurrent (or memoryless) action-value function that learns from transitions.
///
/// Calls within an episode are ordered: [`Learner::begin_episode`], then for every event either
/// [`Learner::action_values`] (acting, no learning) or [`Learner::learn`] (learning from a known
/// step). Both advance the learner's internal state (the recurrent memory) by one observation.
pub trait Learner: Send + 'static {
    /// Creates a learner for `spec` from the configuration text `config` (the learner's own
    /// format; the built-ins use TOML; empty text means defaults).
    fn new(spec: &LearnerSpec, config: &str) -> Result<Self, LearnerError>
    where
        Self: Sized;

    /// Resets the per-episode state (recurrent activations, eligibility traces).
    fn begin_episode(&mut self);

    /// Advances the state by `observation` and writes one action value per action to `values`
    /// (`values.len() == n_actions`). Does not learn.
    fn action_values(
        &mut self,
        observation: &Observation<'_>,
        feasible: u32,
        values: &mut [f32],
    ) -> Result<(), LearnerError>;

    /// Advances the state by the transition's observation, writes the action values computed
    /// there to `values`, and learns from the step (the update of a step completes when the next
    /// observation, or the terminal flag, is known). Returns the TD error of the update completed
    /// by this call, or 0.0 when none completed.
    fn learn(
        &mut self,
        transition: &Transition<'_>,
        values: &mut [f32],
    ) -> Result<f32, LearnerError>;

    /// Serializes everything needed to continue (weights, configuration, spec) as bytes.
    fn save(&self) -> Result<Vec<u8>, LearnerError>;

    /// Restores a learner from bytes written by [`Learner::save`] of the same learner.
    fn load(&mut self, checkpoint: &[u8]) -> Result<(), LearnerError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    enum Inner {
        #[error("checkpoint has 3 bytes")]
        Short,
    }

    #[derive(Debug, thiserror::Error)]
    enum Outer {
        #[error("cannot load")]
        Load(#[source] Inner),
        #[error("cannot load: checkpoint has 3 bytes")]
        Quoting(#[source] Inner),
    }

    #[test]
    fn an_error_crosses_the_abi_with_its_causes_each_once() {
        let e: LearnerError = Outer::Load(Inner::Short).into();
        assert_eq!(error_message(&*e), "cannot load: checkpoint has 3 bytes");
        let e: LearnerError = Outer::Quoting(Inner::Short).into();
        assert_eq!(error_message(&*e), "cannot load: checkpoint has 3 bytes");
        let e: LearnerError = "plain text".into();
        assert_eq!(error_message(&*e), "plain text");
    }
}

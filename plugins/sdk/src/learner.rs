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

impl LearnerSpec {
    /// Checks that `values` has one entry per action ([`StepError::ValuesLen`]).
    pub fn check_values(&self, values: &[f32]) -> Result<(), StepError> {
        let (expected, got) = (self.n_actions, values.len());
        check(got == expected, || StepError::ValuesLen { expected, got })
    }

    /// Checks that `action` is below `n_actions` ([`StepError::Action`]).
    pub fn check_action(&self, action: u32) -> Result<(), StepError> {
        let (got, n_actions) = (action, self.n_actions);
        check((got as usize) < n_actions, || StepError::Action {
            got,
            n_actions,
        })
    }

    /// Checks that `feasible` has a bit set below `n_actions` ([`StepError::NoFeasibleAction`]).
    ///
    /// ```
    /// use engram_plugin::{LearnerSpec, StepError};
    ///
    /// let spec = LearnerSpec { n_actions: 3, n_categories: 2, vector_len: 0, seed: 0 };
    /// assert!(spec.check_feasible(0b100).is_ok());
    /// assert_eq!(
    ///     spec.check_feasible(0b1000),
    ///     Err(StepError::NoFeasibleAction { mask: 0b1000, n_actions: 3 }),
    /// );
    /// assert_eq!(spec.check_category(2), Err(StepError::Category { got: 2, n_categories: 2 }));
    /// assert!(spec.check_values(&[0.0; 3]).is_ok() && spec.check_action(3).is_err());
    /// ```
    pub fn check_feasible(&self, feasible: u32) -> Result<(), StepError> {
        let any = (0..self.n_actions.min(32)).any(|k| feasible & (1 << k) != 0);
        let (mask, n_actions) = (feasible, self.n_actions);
        check(any, || StepError::NoFeasibleAction { mask, n_actions })
    }

    /// Checks that `category` is below `n_categories` ([`StepError::Category`]).
    pub fn check_category(&self, category: u32) -> Result<(), StepError> {
        let (got, n_categories) = (category, self.n_categories);
        check((got as usize) < n_categories, || StepError::Category {
            got,
            n_categories,
        })
    }
}

/// `Ok` when `ok`, else the error `error` makes.
fn check(ok: bool, error: impl FnOnce() -> StepError) -> Result<(), StepError> {
    if ok {
        Ok(())
    } else {
        Err(error())
    }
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

impl Observation<'static> {
    /// An observation of `category` with no model vector: what a learner that reads only the
    /// category sees (a vector-encoding learner needs the field form with its `vector`).
    ///
    /// ```
    /// use engram_plugin::Observation;
    ///
    /// assert_eq!(Observation::of_category(2), Observation { category: 2, vector: &[] });
    /// ```
    pub const fn of_category(category: u32) -> Self {
        Observation {
            category,
            vector: &[],
        }
    }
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

impl Transition<'static> {
    /// A transition whose observation is [`Observation::of_category`]`(category)`, the other
    /// fields in their declaration order: the short form of a step for tests, benchmarks and
    /// learners that read only the category.
    ///
    /// ```
    /// use engram_plugin::{Observation, Transition};
    ///
    /// let step = Transition::of_category(1, 0b011, 0, 0.5, false);
    /// assert_eq!(step.observation, Observation::of_category(1));
    /// assert_eq!((step.feasible, step.action, step.reward, step.terminal), (0b011, 0, 0.5, false));
    /// ```
    pub const fn of_category(
        category: u32,
        feasible: u32,
        action: u32,
        reward: f32,
        terminal: bool,
    ) -> Self {
        Transition {
            observation: Observation::of_category(category),
            feasible,
            action,
            reward,
            terminal,
        }
    }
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

/// A learner's acting half as C99, from [`Learner::export_c`]: what `engram export --c` puts
/// beside the frozen ARAVQ and the task's behaviors so the policy runs on a microcontroller.
///
/// The exporter writes both parts into the generated files after defining
/// `ENGRAM_N_ACTIONS`, `ENGRAM_N_CATEGORIES` and `ENGRAM_VECTOR_LEN` and including
/// `<stdint.h>` and `<string.h>` (for `memcpy`):
///
/// - `header` goes into the weights header: `#define`s for the sizes and the weights as
///   `static const` arrays. Every name starts with `ENGRAM_LEARNER_` or `engram_learner_`.
/// - `source` goes into the policy's one translation unit and defines exactly these two
///   functions (more `static` helpers and `static` state, with the same prefixes, are fine):
///
/// ```c
/// /* Episode start: forget the recurrent state. */
/// static void engram_learner_reset(void);
/// /* One ARAVQ event: advance the state by the observation (`category` and the winning
///  * model vector, ENGRAM_VECTOR_LEN floats) and write ENGRAM_N_ACTIONS action values —
///  * what `action_values` writes for the same call sequence. */
/// static void engram_learner_values(uint32_t category, const float *vector,
///                                   uint32_t feasible, float *values);
/// ```
///
/// The rules: C99, no allocation, no I/O, no global state but `static` variables, and no
/// function of `<math.h>` unless `libm` names it (the exporter states the union in the
/// generated header and links `-lm` only then). The C should give the Rust values exactly
/// (the same operations in the same order, in `float`); what it cannot keep exact it says in
/// `notes`, which the exporter copies into the header's comment.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct CExport {
    /// `#define`s and `static const` weight arrays.
    pub header: String,
    /// `engram_learner_reset`, `engram_learner_values` and their helpers.
    pub source: String,
    /// The `<math.h>` functions `source` calls (e.g. `expf`); empty: none.
    pub libm: Vec<String>,
    /// Where the C may differ from the Rust values (summation order, approximations), one
    /// line each; empty: bit for bit.
    pub notes: Vec<String>,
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

    /// The learner's acting half as C99 ([`CExport`]: its weights as `const` arrays and its
    /// forward pass), for running the policy on a microcontroller (`engram export --c`).
    /// Optional: the default, `None`, says this learner cannot be exported.
    fn export_c(&self) -> Option<Result<CExport, LearnerError>> {
        None
    }
}

/// A [`Learner`] whose methods return the learner's own error type instead of
/// [`LearnerError`]: implement this one and the SDK implements [`Learner`] for you, boxing
/// each error (its message and causes cross the ABI as [`error_message`] gives them).
///
/// Its methods are [`Learner`]'s, one for one, with [`TypedLearner::Error`] in the `Result`s:
/// the typed calls serve the learner's own tests and linked callers (`match` on the variants),
/// and the forwarding impl a learner would otherwise write by hand is gone. Implement either
/// trait, not both. With both in scope, call through one (`Learner::learn(&mut l, ..)`).
///
/// ```
/// use engram_plugin::{
///     Learner, LearnerSpec, Observation, StepError, Transition, TypedLearner,
/// };
///
/// /// One value per action, moved halfway to each reward.
/// pub struct Halfway(Vec<f32>);
///
/// impl TypedLearner for Halfway {
///     type Error = StepError;
///     fn new(spec: &LearnerSpec, _config: &str) -> Result<Self, StepError> {
///         Ok(Halfway(vec![0.0; spec.n_actions]))
///     }
///     fn begin_episode(&mut self) {}
///     fn action_values(&mut self, _: &Observation<'_>, _: u32, values: &mut [f32])
///         -> Result<(), StepError> {
///         values.copy_from_slice(&self.0);
///         Ok(())
///     }
///     fn learn(&mut self, t: &Transition<'_>, values: &mut [f32]) -> Result<f32, StepError> {
///         let n_actions = self.0.len();
///         let w = self.0.get_mut(t.action as usize)
///             .ok_or(StepError::Action { got: t.action, n_actions })?;
///         let td = t.reward - *w;
///         *w += 0.5 * td;
///         values.copy_from_slice(&self.0);
///         Ok(td)
///     }
///     fn save(&self) -> Result<Vec<u8>, StepError> {
///         Ok(self.0.iter().flat_map(|v| v.to_le_bytes()).collect())
///     }
///     fn load(&mut self, _: &[u8]) -> Result<(), StepError> {
///         Ok(())
///     }
/// }
///
/// // `Learner` comes with it: the vtable macros take the type as it is.
/// engram_plugin::learner_vtable!(
///     Halfway, name = "halfway", version = "0.1.0", description = "halfway", max_actions = 4,
/// );
///
/// let spec = LearnerSpec { n_actions: 2, n_categories: 1, vector_len: 0, seed: 0 };
/// let mut l = <Halfway as Learner>::new(&spec, "").unwrap();
/// let mut values = [0.0; 2];
/// let step = Transition::of_category(0, 0b11, 1, 2.0, true);
/// assert_eq!(Learner::learn(&mut l, &step, &mut values).unwrap(), 2.0);
/// // The typed call keeps the error's type; through `Learner` it is boxed, same message.
/// let bad = Transition::of_category(0, 0b11, 5, 0.0, true);
/// let typed = TypedLearner::learn(&mut l, &bad, &mut values).unwrap_err();
/// assert_eq!(typed, StepError::Action { got: 5, n_actions: 2 });
/// let boxed = Learner::learn(&mut l, &bad, &mut values).unwrap_err();
/// assert_eq!(boxed.to_string(), typed.to_string());
/// # let _ = engram_learner_vtable();
/// ```
pub trait TypedLearner: Send + Sized + 'static {
    /// The learner's error: its own `thiserror` enum, for example.
    type Error: std::error::Error + Send + Sync + 'static;

    /// [`Learner::new`].
    fn new(spec: &LearnerSpec, config: &str) -> Result<Self, Self::Error>;

    /// [`Learner::begin_episode`].
    fn begin_episode(&mut self);

    /// [`Learner::action_values`].
    fn action_values(
        &mut self,
        observation: &Observation<'_>,
        feasible: u32,
        values: &mut [f32],
    ) -> Result<(), Self::Error>;

    /// [`Learner::learn`].
    fn learn(
        &mut self,
        transition: &Transition<'_>,
        values: &mut [f32],
    ) -> Result<f32, Self::Error>;

    /// [`Learner::save`].
    fn save(&self) -> Result<Vec<u8>, Self::Error>;

    /// [`Learner::load`].
    fn load(&mut self, checkpoint: &[u8]) -> Result<(), Self::Error>;

    /// As [`Learner::export_c`]: the acting half as C99, or `None` (the default) when this
    /// learner cannot be exported.
    fn export_c(&self) -> Option<Result<CExport, Self::Error>> {
        None
    }
}

impl<T: TypedLearner> Learner for T {
    fn new(spec: &LearnerSpec, config: &str) -> Result<Self, LearnerError> {
        <T as TypedLearner>::new(spec, config).map_err(Into::into)
    }

    fn begin_episode(&mut self) {
        <T as TypedLearner>::begin_episode(self);
    }

    fn action_values(
        &mut self,
        observation: &Observation<'_>,
        feasible: u32,
        values: &mut [f32],
    ) -> Result<(), LearnerError> {
        <T as TypedLearner>::action_values(self, observation, feasible, values).map_err(Into::into)
    }

    fn learn(
        &mut self,
        transition: &Transition<'_>,
        values: &mut [f32],
    ) -> Result<f32, LearnerError> {
        <T as TypedLearner>::learn(self, transition, values).map_err(Into::into)
    }

    fn save(&self) -> Result<Vec<u8>, LearnerError> {
        <T as TypedLearner>::save(self).map_err(Into::into)
    }

    fn load(&mut self, checkpoint: &[u8]) -> Result<(), LearnerError> {
        <T as TypedLearner>::load(self, checkpoint).map_err(Into::into)
    }

    fn export_c(&self) -> Option<Result<CExport, LearnerError>> {
        <T as TypedLearner>::export_c(self).map(|r| r.map_err(Into::into))
    }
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

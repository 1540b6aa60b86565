//! [`RlLstmConfig`]: learning parameters, network shape and initialisation, read from TOML.

use engram_plugin::config::Presets;
use serde::{Deserialize, Serialize};

use crate::RlLstmError;

/// How an observation becomes the network's input vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Encoding {
    /// One input per event category, 1 for the observation's category and 0 elsewhere
    /// (TOML `"one-hot"`). Input length `n_categories`.
    #[serde(rename = "one-hot")]
    OneHot,
    /// The observation's model vector as it is (TOML `"vector"`). Input length `vector_len`.
    #[serde(rename = "vector")]
    Vector,
}

/// Configuration of an [`crate::RlLstm`] learner.
///
/// In TOML every key is optional; missing keys take the values of the chosen preset
/// (`preset = "default"` or `preset = "paper"`, default `"default"`). Unknown keys are errors.
///
/// ```toml
/// preset = "paper"   # alpha = 1e-4, gamma = 0.95, lambda = 0.8, kappa = 0.2
/// cells = 4
/// encoding = "vector"
/// ```
///
/// The two presets share the network (shape and initialisation) and differ in the learning
/// rate only: [`RlLstmConfig::paper`] keeps the paper's α = 1e-4; the default uses a larger α
/// that solves the T-maze benchmark in far fewer iterations (see BENCHMARKS.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RlLstmConfig {
    /// Learning rate α of eq. 10. Default 0.01; paper 1e-4.
    pub alpha: f32,
    /// Discount factor γ of eq. 9, in `[0, 1]`. Default and paper 0.95.
    pub gamma: f32,
    /// Trace decay λ of eq. 11, in `[0, 1]`. Default and paper 0.8.
    pub lambda: f32,
    /// Advantage scaling κ of eq. 9, in `(0, 1]`; 1 is Q-learning. Default and paper 0.2.
    pub kappa: f32,
    /// Number of memory cells, each with its own input, forget and output gate. Default 4.
    pub cells: usize,
    /// Number of standard (logistic) hidden units. Default 3.
    pub hidden: usize,
    /// Input encoding. Default [`Encoding::OneHot`].
    pub encoding: Encoding,
    /// Weights start uniform in `[-init_range, init_range]`. Default 0.3.
    pub init_range: f32,
    /// Added to every input gate's bias weight at initialisation. Negative values start the
    /// gates mostly closed (so the cells are not flooded by every event) but slow learning on
    /// the T-maze (-1 takes ~1.6× the episodes of 0). Default 0.0.
    pub input_gate_bias: f32,
    /// Added to every forget gate's bias weight at initialisation. Positive: the cells start
    /// by remembering (σ(5) = 0.993 per step), so a cue survives a long corridor; at 1 the cue
    /// fades and long corridors take many times longer. Default 5.0.
    pub forget_gate_bias: f32,
    /// Added to every output gate's bias weight at initialisation. Negative values hide the
    /// cells' state at first, which on the T-maze only delays learning (-1 takes ~2× the
    /// episodes of 0). Default 0.0.
    pub output_gate_bias: f32,
}

impl Default for RlLstmConfig {
    fn default() -> Self {
        Self {
            alpha: 0.01,
            gamma: 0.95,
            lambda: 0.8,
            kappa: 0.2,
            cells: 4,
            hidden: 3,
            encoding: Encoding::OneHot,
            init_range: 0.3,
            input_gate_bias: 0.0,
            forget_gate_bias: 5.0,
            output_gate_bias: 0.0,
        }
    }
}

/// The presets TOML `preset = NAME` chooses from; the first is the default.
const PRESETS: Presets<RlLstmConfig> = Presets {
    learner: "rl-lstm",
    presets: &[
        ("default", RlLstmConfig::default),
        ("paper", RlLstmConfig::paper),
    ],
};

impl RlLstmConfig {
    /// The paper's learning parameters (§III): α = 1e-4, γ = 0.95, λ = 0.8, κ = 0.2, on the
    /// default network. TOML `preset = "paper"`.
    pub fn paper() -> Self {
        Self {
            alpha: 1e-4,
            ..Self::default()
        }
    }

    /// The preset called `name` (`"default"` or `"paper"`), if there is one.
    pub fn preset(name: &str) -> Option<Self> {
        PRESETS.get(name)
    }

    /// Parses TOML text (empty text gives [`RlLstmConfig::default`]) and validates it.
    pub fn from_toml(text: &str) -> Result<Self, RlLstmError> {
        let c = PRESETS.from_toml(text)?;
        c.validate()?;
        Ok(c)
    }

    /// Writes the configuration as TOML text that [`RlLstmConfig::from_toml`] reads back.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a flat struct of numbers and an enum always serializes")
    }

    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), RlLstmError> {
        fn check(
            ok: bool,
            key: &'static str,
            expected: &'static str,
            got: impl ToString,
        ) -> Result<(), RlLstmError> {
            if ok {
                Ok(())
            } else {
                Err(RlLstmError::ConfigValue {
                    key,
                    expected,
                    got: got.to_string(),
                })
            }
        }
        let finite = |x: f32| x.is_finite();
        check(
            finite(self.alpha) && self.alpha >= 0.0,
            "alpha",
            "a finite number >= 0",
            self.alpha,
        )?;
        check(
            (0.0..=1.0).contains(&self.gamma),
            "gamma",
            "in [0, 1]",
            self.gamma,
        )?;
        check(
            (0.0..=1.0).contains(&self.lambda),
            "lambda",
            "in [0, 1]",
            self.lambda,
        )?;
        check(
            self.kappa > 0.0 && self.kappa <= 1.0,
            "kappa",
            "in (0, 1]",
            self.kappa,
        )?;
        check(
            (1..=1024).contains(&self.cells),
            "cells",
            "in 1..=1024",
            self.cells,
        )?;
        check(self.hidden <= 1024, "hidden", "in 0..=1024", self.hidden)?;
        check(
            finite(self.init_range) && self.init_range >= 0.0,
            "init_range",
            "a finite number >= 0",
            self.init_range,
        )?;
        check(
            finite(self.input_gate_bias),
            "input_gate_bias",
            "finite",
            self.input_gate_bias,
        )?;
        check(
            finite(self.forget_gate_bias),
            "forget_gate_bias",
            "finite",
            self.forget_gate_bias,
        )?;
        check(
            finite(self.output_gate_bias),
            "output_gate_bias",
            "finite",
            self.output_gate_bias,
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_text_gives_the_defaults() {
        assert_eq!(
            RlLstmConfig::from_toml("").unwrap(),
            RlLstmConfig::default()
        );
    }

    #[test]
    fn the_paper_preset_has_the_papers_parameters() {
        let c = RlLstmConfig::from_toml("preset = \"paper\"").unwrap();
        assert_eq!(
            (c.alpha, c.gamma, c.lambda, c.kappa),
            (1e-4, 0.95, 0.8, 0.2)
        );
    }

    #[test]
    fn keys_override_the_preset() {
        let c = RlLstmConfig::from_toml("preset = \"paper\"\ncells = 7\nencoding = \"vector\"")
            .unwrap();
        assert_eq!(c.cells, 7);
        assert_eq!(c.encoding, Encoding::Vector);
        assert_eq!(c.alpha, 1e-4);
    }

    #[test]
    fn unknown_keys_are_rejected_by_name() {
        let e = RlLstmConfig::from_toml("celss = 3")
            .unwrap_err()
            .to_string();
        assert!(e.contains("celss"), "{e}");
    }

    #[test]
    fn out_of_range_values_name_key_and_value() {
        let e = RlLstmConfig::from_toml("kappa = 0.0")
            .unwrap_err()
            .to_string();
        assert!(e.contains("kappa") && e.contains("(0, 1]"), "{e}");
        let e = RlLstmConfig::from_toml("preset = \"fast\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("fast"), "{e}");
    }

    #[test]
    fn toml_round_trips() {
        let c = RlLstmConfig {
            cells: 9,
            encoding: Encoding::Vector,
            ..RlLstmConfig::paper()
        };
        assert_eq!(RlLstmConfig::from_toml(&c.to_toml()).unwrap(), c);
    }
}

//! [`AravqConfig`]: the parameters of eq. 1–3, the novelty measure and the input scaling.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::AravqError;

/// How novelty d_M(t) is measured against the model vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Novelty {
    /// The paper's (Bakker et al. 2003, §II): the Euclidean distance from the buffer mean x̄(t)
    /// to the nearest model vector.
    #[default]
    Mean,
    /// Linåker & Niklasson's set distance: the mean over the n buffered frames of each frame's
    /// distance to its own nearest model vector. Costs n times the winner search.
    Set,
}

/// Declared input scaling: raw component `i` maps to `(raw - min[i]) / (max[i] - min[i])`, so
/// `[min, max]` becomes `[0, 1]` (values outside are not clipped). Both arrays empty (the
/// default) means identity. ARAVQ's distances (δ, ε) are in scaled units, so inputs should be
/// scaled to a common range (paper §VI: "the data are scaled to fit").
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputScale {
    /// Raw value mapped to 0, per dimension.
    pub min: Vec<f32>,
    /// Raw value mapped to 1, per dimension.
    pub max: Vec<f32>,
}

impl InputScale {
    /// True when no scaling is declared (both arrays empty).
    pub fn is_identity(&self) -> bool {
        self.min.is_empty() && self.max.is_empty()
    }

    /// Scales `raw` into `out` (same length as `raw`; both must have the declared dimension
    /// unless the scale is the identity). Used by the extractor on every frame and by callers
    /// that want to plot frames in model-vector space.
    pub fn apply(&self, raw: &[f32], out: &mut [f32]) {
        if self.is_identity() {
            out.copy_from_slice(raw);
            return;
        }
        for (((o, &x), &lo), &hi) in out.iter_mut().zip(raw).zip(&self.min).zip(&self.max) {
            *o = (x - lo) / (hi - lo);
        }
    }
}

/// ARAVQ parameters. `Default` gives the paper's values (Bakker et al. 2003, §VI:
/// δ = .3, ε = .8, n = 10, β = .001), the paper's novelty measure, no scaling, adaptation on
/// and no cap on the number of model vectors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AravqConfig {
    /// δ: how much farther than d_x(t) the nearest model vector must be for x̄(t) to count as
    /// novel (eq. 1). Must be finite and > 0. Default 0.3.
    pub delta: f32,
    /// ε: stability threshold on d_x(t) (eq. 1, 2); the adaptation gate is ε/2 (eq. 3).
    /// Must be finite and > 0. Default 0.8.
    pub epsilon: f32,
    /// n: number of frames in the input buffer. Must be ≥ 1. Default 10.
    pub buffer_len: usize,
    /// β: adaptation rate of the winning model vector (eq. 3), in [0, 1]. Default 0.001.
    pub beta: f32,
    /// How novelty d_M(t) is measured. Default [`Novelty::Mean`] (the paper's).
    pub novelty: Novelty,
    /// Declared input scaling. Default: identity.
    pub scale: InputScale,
    /// Weights by sensor name, on top of `scale`: a component of weight w counts w times its
    /// scaled value, so w² times in the squared distance (`light = 2.0`: the one light reading
    /// weighs as much as four IR readings). Names are the source's sensor names, so they hold
    /// for any robot's layout; [`AravqConfig::apply_weights`] turns them into `scale` once the
    /// names are known (the pipeline does it before any node starts). Default: none.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub weights: BTreeMap<String, f32>,
    /// false freezes the model vectors: no allocation and no adaptation, winners and events
    /// only (for a pipeline started from a saved set). Default true.
    pub adapt: bool,
    /// Largest number of model vectors to allocate; 0 means no cap. At the cap a novel x̄ is
    /// refused (counted as `refused_novel` in the extractor's report): no vector is added, the
    /// nearest one wins and adapts as usual. Default [`DEFAULT_MAX_MODELS`] (64), so an endless
    /// adapting run holds a bounded set.
    pub max_models: usize,
}

impl Default for AravqConfig {
    fn default() -> Self {
        Self {
            delta: 0.3,
            epsilon: 0.8,
            buffer_len: 10,
            beta: 0.001,
            novelty: Novelty::Mean,
            scale: InputScale::default(),
            weights: BTreeMap::new(),
            adapt: true,
            max_models: DEFAULT_MAX_MODELS,
        }
    }
}

/// The default cap on model vectors: 8× the paper's 8 (its T-maze set), so no
/// run that learns hits it, while an endless adapting run on a drifting or broken sensor keeps
/// a bounded set — 64 × dim floats, and a winner search of 64 distances per frame.
pub const DEFAULT_MAX_MODELS: usize = 64;

/// Largest δ and ε accepted.
pub const MAX_DISTANCE: f32 = 1e6;
/// Longest input buffer, frames.
pub const MAX_BUFFER_LEN: usize = 10_000;
/// Largest cap on the number of model vectors.
pub const MAX_MODELS: usize = 100_000;

fn invalid(field: impl Into<String>, value: impl ToString, reason: &str) -> AravqError {
    AravqError::InvalidConfig {
        field: field.into(),
        value: value.to_string(),
        reason: reason.to_string(),
    }
}

impl AravqConfig {
    /// Folds [`AravqConfig::weights`] into [`AravqConfig::scale`] for frames whose components are
    /// called `names` (the identity scale becomes `[0, 1]` per component first), and empties
    /// the weights. The error names a weight whose sensor is not in `names`, or a weight that
    /// is not a finite number > 0.
    pub fn apply_weights<S: AsRef<str>>(&mut self, names: &[S]) -> Result<(), AravqError> {
        if self.weights.is_empty() {
            return Ok(());
        }
        let dim = names.len();
        if self.scale.is_identity() {
            self.scale.min = vec![0.0; dim];
            self.scale.max = vec![1.0; dim];
        }
        if self.scale.min.len() != dim || self.scale.max.len() != dim {
            return Err(invalid(
                "scale",
                format!("{} / {} values", self.scale.min.len(), self.scale.max.len()),
                &format!("must hold one value per sensor ({dim}) to weight them"),
            ));
        }
        for (name, &w) in &self.weights {
            if !(w.is_finite() && w > 0.0 && w <= MAX_DISTANCE) {
                return Err(invalid(
                    format!("weights.{name}"),
                    w,
                    "must be a number in (0, 1e6]",
                ));
            }
            let Some(i) = names.iter().position(|n| n.as_ref() == name) else {
                let known: Vec<&str> = names.iter().map(AsRef::as_ref).collect();
                return Err(invalid(
                    format!("weights.{name}"),
                    w,
                    &format!("no sensor is called `{name}`; the source's sensors are {known:?}"),
                ));
            };
            let (lo, hi) = (self.scale.min[i], self.scale.max[i]);
            self.scale.max[i] = lo + (hi - lo) / w;
        }
        self.weights.clear();
        Ok(())
    }

    /// Checks every field for input frames of `dim` components; the error names the first bad
    /// field and its value.
    pub fn validate(&self, dim: usize) -> Result<(), AravqError> {
        if dim == 0 {
            return Err(invalid("dim", dim, "the input dimension must be ≥ 1"));
        }
        if !(self.delta.is_finite() && self.delta > 0.0 && self.delta <= MAX_DISTANCE) {
            return Err(invalid(
                "delta",
                self.delta,
                "must be in (0, 1e6] (with δ = 0 a constant input allocates a duplicate every frame)",
            ));
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0 && self.epsilon <= MAX_DISTANCE) {
            return Err(invalid("epsilon", self.epsilon, "must be in (0, 1e6]"));
        }
        if !(1..=MAX_BUFFER_LEN).contains(&self.buffer_len) {
            return Err(invalid("buffer_len", self.buffer_len, "must be 1..=10000"));
        }
        if self.max_models > MAX_MODELS {
            return Err(invalid(
                "max_models",
                self.max_models,
                "must be 0..=100000 (0: no cap)",
            ));
        }
        if self
            .buffer_len
            .checked_mul(dim)
            .is_none_or(|c| c > isize::MAX as usize / 8)
        {
            return Err(invalid(
                "buffer_len",
                self.buffer_len,
                &format!("buffer_len × dim ({dim}) is too large to allocate"),
            ));
        }
        if !(0.0..=1.0).contains(&self.beta) {
            return Err(invalid("beta", self.beta, "must be in [0, 1]"));
        }
        if let Some(name) = self.weights.keys().next() {
            return Err(invalid(
                format!("weights.{name}"),
                self.weights[name],
                "weights are by sensor name: fold them into the scale with \
                 AravqConfig::apply_weights before the extractor starts",
            ));
        }
        let s = &self.scale;
        if !s.is_identity() {
            if s.min.len() != dim {
                return Err(invalid(
                    "scale.min",
                    format!("{} values", s.min.len()),
                    &format!("must hold one value per input dimension ({dim}), or be empty with scale.max"),
                ));
            }
            if s.max.len() != dim {
                return Err(invalid(
                    "scale.max",
                    format!("{} values", s.max.len()),
                    &format!("must hold one value per input dimension ({dim}), or be empty with scale.min"),
                ));
            }
            for (i, (&lo, &hi)) in s.min.iter().zip(&s.max).enumerate() {
                if !lo.is_finite() {
                    return Err(invalid(format!("scale.min[{i}]"), lo, "must be finite"));
                }
                if !hi.is_finite() {
                    return Err(invalid(format!("scale.max[{i}]"), hi, "must be finite"));
                }
                if lo >= hi {
                    return Err(invalid(
                        format!("scale.min[{i}]"),
                        lo,
                        &format!("must be < scale.max[{i}] = {hi}"),
                    ));
                }
                if !(hi - lo).is_finite() {
                    return Err(invalid(
                        format!("scale.max[{i}]"),
                        hi,
                        &format!("range max − min overflows f32 (min = {lo})"),
                    ));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_weight_divides_the_range_of_its_sensor() {
        let mut c = AravqConfig::default();
        c.weights.insert("light".into(), 2.0);
        assert!(c.validate(3).is_err(), "unresolved weights are refused");
        c.apply_weights(&["IR1", "IR2", "light"]).unwrap();
        assert!(c.weights.is_empty());
        assert_eq!(c.scale.min, vec![0.0, 0.0, 0.0]);
        assert_eq!(c.scale.max, vec![1.0, 1.0, 0.5]);
        let mut out = [0.0; 3];
        c.scale.apply(&[0.5, 0.5, 0.5], &mut out);
        assert_eq!(out, [0.5, 0.5, 1.0]);
        c.validate(3).unwrap();
    }

    #[test]
    fn a_weight_applies_on_top_of_a_declared_range() {
        let mut c = AravqConfig::default();
        c.scale.min = vec![100.0, 0.0];
        c.scale.max = vec![4100.0, 1.0];
        c.weights.insert("cam".into(), 4.0);
        c.apply_weights(&["cam", "ir"]).unwrap();
        assert_eq!(c.scale.max, vec![1100.0, 1.0]);
    }

    #[test]
    fn a_weight_for_an_unknown_sensor_or_of_a_bad_value_is_named() {
        let mut c = AravqConfig::default();
        c.weights.insert("lamp".into(), 2.0);
        let e = c.apply_weights(&["IR1", "light"]).unwrap_err().to_string();
        assert!(e.contains("weights.lamp") && e.contains("\"light\""), "{e}");
        let mut c = AravqConfig::default();
        c.weights.insert("light".into(), 0.0);
        let e = c.apply_weights(&["light"]).unwrap_err().to_string();
        assert!(e.contains("weights.light"), "{e}");
    }

    fn err_text(c: &AravqConfig, dim: usize) -> String {
        c.validate(dim).unwrap_err().to_string()
    }

    #[test]
    fn distances_buffer_and_model_cap_have_upper_bounds() {
        let cases: [(&str, AravqConfig); 4] = [
            (
                "delta",
                AravqConfig {
                    delta: 1e7,
                    ..Default::default()
                },
            ),
            (
                "epsilon",
                AravqConfig {
                    epsilon: f32::INFINITY,
                    ..Default::default()
                },
            ),
            (
                "buffer_len",
                AravqConfig {
                    buffer_len: 10_001,
                    ..Default::default()
                },
            ),
            (
                "max_models",
                AravqConfig {
                    max_models: 100_001,
                    ..Default::default()
                },
            ),
        ];
        for (field, c) in cases {
            match c.validate(5) {
                Err(AravqError::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
    }

    #[test]
    fn default_is_the_papers_parameters() {
        let c = AravqConfig::default();
        assert_eq!(
            (c.delta, c.epsilon, c.buffer_len, c.beta),
            (0.3, 0.8, 10, 0.001)
        );
        assert_eq!(c.novelty, Novelty::Mean);
        assert!(c.adapt && c.max_models == DEFAULT_MAX_MODELS && c.scale.is_identity());
        c.validate(5).unwrap();
    }

    #[test]
    fn each_bad_field_is_named_with_its_value() {
        let base = AravqConfig::default();
        let cases: Vec<(AravqConfig, usize, &str)> = vec![
            (
                AravqConfig {
                    epsilon: 0.0,
                    ..base.clone()
                },
                5,
                "`epsilon` = 0",
            ),
            (
                AravqConfig {
                    epsilon: -1.0,
                    ..base.clone()
                },
                5,
                "`epsilon` = -1",
            ),
            (
                AravqConfig {
                    epsilon: f32::NAN,
                    ..base.clone()
                },
                5,
                "`epsilon` = NaN",
            ),
            (
                AravqConfig {
                    delta: 0.0,
                    ..base.clone()
                },
                5,
                "`delta` = 0",
            ),
            (
                AravqConfig {
                    buffer_len: 0,
                    ..base.clone()
                },
                5,
                "`buffer_len` = 0",
            ),
            (
                AravqConfig {
                    beta: 1.5,
                    ..base.clone()
                },
                5,
                "`beta` = 1.5",
            ),
            (
                AravqConfig {
                    beta: -0.1,
                    ..base.clone()
                },
                5,
                "`beta` = -0.1",
            ),
            (
                AravqConfig {
                    beta: f32::NAN,
                    ..base.clone()
                },
                5,
                "`beta` = NaN",
            ),
            (base.clone(), 0, "`dim` = 0"),
            (
                AravqConfig {
                    scale: InputScale {
                        min: vec![0.0; 4],
                        max: vec![1.0; 5],
                    },
                    ..base.clone()
                },
                5,
                "`scale.min` = 4 values",
            ),
            (
                AravqConfig {
                    scale: InputScale {
                        min: vec![0.0; 2],
                        max: vec![1.0, 0.0],
                    },
                    ..base.clone()
                },
                2,
                "`scale.min[1]` = 0: must be < scale.max[1] = 0",
            ),
            (
                AravqConfig {
                    scale: InputScale {
                        min: vec![0.0, f32::INFINITY],
                        max: vec![1.0, 2.0],
                    },
                    ..base.clone()
                },
                2,
                "`scale.min[1]` = inf",
            ),
        ];
        for (c, dim, want) in cases {
            let got = err_text(&c, dim);
            assert!(got.contains(want), "expected {want:?} in {got:?}");
        }
    }

    #[test]
    fn serde_rejects_unknown_fields_and_fills_defaults() {
        let c: AravqConfig = serde_json::from_str(
            r#"{"epsilon": 0.5, "novelty": "set", "scale": {"min": [0], "max": [2]}}"#,
        )
        .unwrap();
        assert_eq!(c.epsilon, 0.5);
        assert_eq!(c.delta, 0.3);
        assert_eq!(c.novelty, Novelty::Set);
        c.validate(1).unwrap();
        let e = serde_json::from_str::<AravqConfig>(r#"{"epsilom": 0.5}"#).unwrap_err();
        assert!(e.to_string().contains("epsilom"), "{e}");
    }

    #[test]
    fn scale_maps_min_max_to_unit_range() {
        let s = InputScale {
            min: vec![0.0, -2.0],
            max: vec![10.0, 2.0],
        };
        let mut out = [0.0; 2];
        s.apply(&[5.0, 2.0], &mut out);
        assert_eq!(out, [0.5, 1.0]);
        InputScale::default().apply(&[3.0, 4.0], &mut out);
        assert_eq!(out, [3.0, 4.0]);
    }
}

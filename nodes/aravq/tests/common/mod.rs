//! What the ARAVQ property tests share.

use engram_aravq::{AravqConfig, InputScale, Novelty};

/// A drawn configuration (δ, ε, n, β, novelty, adapt, max_models, per-dimension (min, span)
/// of the input scale) as an [`AravqConfig`].
pub type Drawn = (
    f32,
    f32,
    usize,
    f32,
    Novelty,
    bool,
    usize,
    Option<Vec<(f32, f32)>>,
);

/// The [`AravqConfig`] of a [`Drawn`] tuple: the scale's max is its min plus the span.
pub fn config_of(drawn: Drawn) -> AravqConfig {
    let (delta, epsilon, buffer_len, beta, novelty, adapt, max_models, scale) = drawn;
    let scale = scale.map_or_else(InputScale::default, |v| InputScale {
        min: v.iter().map(|p| p.0).collect(),
        max: v.iter().map(|p| p.0 + p.1).collect(),
    });
    AravqConfig {
        delta,
        epsilon,
        buffer_len,
        beta,
        novelty,
        scale,
        weights: Default::default(),
        adapt,
        max_models,
    }
}

//! The acting half of [`crate::RlLstm`] as C99 ([`engram_plugin::CExport`]): the weights as one
//! `static const` array with the same padded rows as [`Lstm`], and the forward pass with the
//! same operations in the same order, in `float` — so the C gives the Rust action values bit for
//! bit. `exp` is the network's own branch-free polynomial (no `<math.h>`), the dot products use
//! the same eight lane accumulators and the same final sums.

use std::fmt::Write;

use engram_plugin::CExport;

use crate::network::{Lstm, EXP_CLAMP, EXP_LN2_HI, EXP_LN2_LO, EXP_LOG2E, EXP_POLY, EXP_ROUND};
use crate::Encoding;

/// `x` as a C `float` literal that parses to the same bits (Rust's shortest round-trip form).
pub(crate) fn c_float(x: f32) -> String {
    if x.is_nan() {
        return "(0.0f / 0.0f)".into();
    }
    if x.is_infinite() {
        return if x > 0.0 {
            "(1.0f / 0.0f)"
        } else {
            "(-1.0f / 0.0f)"
        }
        .into();
    }
    let s = format!("{x:e}");
    // `{:e}` gives `1e0`, `-2.5e-3`: valid C with a trailing `f` once it has a point.
    let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
    let mantissa = if mantissa.contains('.') {
        mantissa.to_string()
    } else {
        format!("{mantissa}.0")
    };
    format!("{mantissa}e{exponent}f")
}

/// The C export of `net` read with `encoding`.
pub(crate) fn export(net: &Lstm, encoding: Encoding) -> CExport {
    let (n_in, c, h, k) = (net.n_in(), net.cells(), net.hidden(), net.n_out());
    let stride = net.stride();
    let rows = net.rows();
    let mut header = String::new();
    let w = &mut header;
    let _ = writeln!(
        w,
        "/* rl-lstm: LSTM with forget gates, {c} cells, {h} hidden units, {k} linear outputs. */"
    );
    for (name, v) in [
        ("N_IN", n_in),
        ("CELLS", c),
        ("HIDDEN", h),
        ("N_OUT", k),
        ("SOURCE_LEN", net.source_len()),
        ("STRIDE", stride),
        ("ROWS", rows),
        ("ONE_HOT", (encoding == Encoding::OneHot) as usize),
    ] {
        let _ = writeln!(w, "#define ENGRAM_LEARNER_{name} {v}");
    }
    let _ = writeln!(
        w,
        "/* Weights, row after row [in x C | forget x C | cell x C | out x C | hidden x H | \
         outputs x K], each row over the source [input | y_c(t-1) | y_h(t-1) | 1] padded with \
         zeros to ENGRAM_LEARNER_STRIDE. */"
    );
    let _ = writeln!(
        w,
        "static const float engram_learner_w[ENGRAM_LEARNER_ROWS * ENGRAM_LEARNER_STRIDE] = {{"
    );
    for row in net.padded_weights().chunks(stride) {
        let cells: Vec<String> = row.iter().map(|&x| c_float(x)).collect();
        let _ = writeln!(w, "    {},", cells.join(", "));
    }
    let _ = writeln!(w, "}};");

    let [c1, c2, c3, c4, c5, c6] = EXP_POLY.map(c_float);
    let input = match encoding {
        Encoding::OneHot => "    (void)vector;\n    \
             for (i = 0; i < ENGRAM_LEARNER_N_IN; i++) engram_learner_u[i] = 0.0f;\n    \
             if (category < ENGRAM_LEARNER_N_IN) engram_learner_u[category] = 1.0f;\n"
            .to_string(),
        Encoding::Vector => "    (void)category;\n    \
             for (i = 0; i < ENGRAM_LEARNER_N_IN; i++) engram_learner_u[i] = vector[i];\n"
            .to_string(),
    };
    let source = format!(
        r#"/* rl-lstm forward pass: the Rust `Lstm::forward`, operation for operation. */
#define ENGRAM_LEARNER_GATES (4 * ENGRAM_LEARNER_CELLS + ENGRAM_LEARNER_HIDDEN)
#define ENGRAM_LEARNER_REC (ENGRAM_LEARNER_CELLS + ENGRAM_LEARNER_HIDDEN)
#define ENGRAM_LEARNER_BIAS (ENGRAM_LEARNER_SOURCE_LEN - 1)

/* Source u(t) = [input | y_c(t-1) | y_h(t-1) | 1] and output source v(t) (padded). */
static float engram_learner_u[ENGRAM_LEARNER_STRIDE];
static float engram_learner_v[ENGRAM_LEARNER_STRIDE];
/* Net inputs, then activations, of the gate, cell-input and hidden rows. */
static float engram_learner_act[ENGRAM_LEARNER_GATES];
/* CEC states z(t). */
static float engram_learner_z[ENGRAM_LEARNER_CELLS];

/* e^x, the network's branch-free Cody-Waite reduction and degree-6 polynomial (not expf). */
static float engram_learner_exp(float x) {{
    float big, n, r, p, scale;
    uint32_t bits;
    if (x < {lo}) x = {lo};
    if (x > {hi}) x = {hi};
    big = x * {log2e} + {round};
    n = big - {round};
    r = (x - n * {ln2_hi}) - n * {ln2_lo};
    p = 1.0f + r * ({c1} + r * ({c2} + r * ({c3} + r * ({c4} + r * ({c5} + r * {c6})))));
    memcpy(&bits, &big, sizeof bits);
    /* Unsigned: the same bits as Rust's wrapping i32 arithmetic, without C's signed shift. */
    bits = (bits - 0x4B400000u + 127u) << 23;
    memcpy(&scale, &bits, sizeof scale);
    return p * scale;
}}

static float engram_learner_sigmoid(float x) {{
    return 1.0f / (1.0f + engram_learner_exp(-x));
}}

/* Dot product over a padded row: eight lane accumulators, then the same pairwise sums. */
static float engram_learner_dot(const float *a, const float *b) {{
    float acc[8] = {{0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f}};
    float s0, s1, s2, s3;
    int i, l;
    for (i = 0; i < ENGRAM_LEARNER_STRIDE; i += 8) {{
        for (l = 0; l < 8; l++) acc[l] += a[i + l] * b[i + l];
    }}
    s0 = acc[0] + acc[4];
    s1 = acc[1] + acc[5];
    s2 = acc[2] + acc[6];
    s3 = acc[3] + acc[7];
    return (s0 + s2) + (s1 + s3);
}}

static void engram_learner_reset(void) {{
    int i;
    for (i = 0; i < ENGRAM_LEARNER_STRIDE; i++) {{
        engram_learner_u[i] = 0.0f;
        engram_learner_v[i] = 0.0f;
    }}
    engram_learner_u[ENGRAM_LEARNER_BIAS] = 1.0f;
    engram_learner_v[ENGRAM_LEARNER_BIAS] = 1.0f;
    for (i = 0; i < ENGRAM_LEARNER_CELLS; i++) engram_learner_z[i] = 0.0f;
}}

static void engram_learner_values(uint32_t category, const float *vector, uint32_t feasible,
                                  float *values) {{
    const int c = ENGRAM_LEARNER_CELLS, n_in = ENGRAM_LEARNER_N_IN;
    float z_prev, sz;
    int i, j;
    (void)feasible;
{input}    for (i = 0; i < ENGRAM_LEARNER_REC; i++) engram_learner_u[n_in + i] = engram_learner_v[n_in + i];
    for (i = 0; i < ENGRAM_LEARNER_GATES; i++)
        engram_learner_act[i] =
            engram_learner_dot(&engram_learner_w[i * ENGRAM_LEARNER_STRIDE], engram_learner_u);
    for (i = 0; i < ENGRAM_LEARNER_GATES; i++)
        engram_learner_act[i] = engram_learner_sigmoid(engram_learner_act[i]);
    for (j = 0; j < c; j++) {{
        const float y_in = engram_learner_act[j], y_fg = engram_learner_act[c + j];
        const float g = 4.0f * engram_learner_act[2 * c + j] - 2.0f;
        z_prev = engram_learner_z[j];
        engram_learner_z[j] = y_fg * z_prev + y_in * g;
    }}
    for (j = 0; j < c; j++) {{
        sz = engram_learner_sigmoid(engram_learner_z[j]);
        engram_learner_v[n_in + j] = engram_learner_act[3 * c + j] * (2.0f * sz - 1.0f);
    }}
    for (i = 0; i < n_in; i++) engram_learner_v[i] = engram_learner_u[i];
    for (i = 0; i < ENGRAM_LEARNER_HIDDEN; i++)
        engram_learner_v[n_in + c + i] = engram_learner_act[4 * c + i];
    for (i = 0; i < ENGRAM_LEARNER_N_OUT; i++)
        values[i] = engram_learner_dot(
            &engram_learner_w[(ENGRAM_LEARNER_GATES + i) * ENGRAM_LEARNER_STRIDE], engram_learner_v);
}}
"#,
        lo = c_float(EXP_CLAMP.0),
        hi = c_float(EXP_CLAMP.1),
        log2e = c_float(EXP_LOG2E),
        round = c_float(EXP_ROUND),
        ln2_hi = c_float(EXP_LN2_HI),
        ln2_lo = c_float(EXP_LN2_LO),
    );
    CExport {
        header,
        source,
        libm: Vec::new(),
        notes: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_c_float_literal_parses_back_to_the_same_bits() {
        for x in [
            0.0f32,
            -0.0,
            1.0,
            0.1,
            -2.121_944_4e-4,
            f32::MIN,
            f32::MAX,
            1e-45,
            12_582_912.0,
            std::f32::consts::LOG2_E,
        ] {
            let lit = c_float(x);
            let back: f32 = lit.trim_end_matches('f').parse().unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{x} -> {lit}");
            assert!(lit.contains('.') && lit.ends_with('f'), "{lit}");
        }
    }
}

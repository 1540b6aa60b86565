//! [`Lstm`]: the LSTM network with forget gates (paper eq. 4–8), its truncated-RTRL partials,
//! eligibility traces and weight update, on flat `f32` buffers.
//!
//! # Topology (Bakker 2002, RL-LSTM)
//!
//! ```text
//!  source u(t) = [ x(t) | y_c(t-1) | y_h(t-1) | 1 ]      (input, recurrent cells, recurrent hidden, bias)
//!    ├─> input gates  y_in = σ(W_in  u)          one per cell
//!    ├─> forget gates y_φ  = σ(W_φ   u)          one per cell
//!    ├─> cell inputs  g    = 4σ(W_c  u) − 2      in [−2, 2]
//!    ├─> output gates y_out= σ(W_out u)
//!    └─> hidden units y_h  = σ(W_h   u)
//!  CEC  z(t)   = y_φ z(t−1) + y_in g                                   (eq. 6)
//!  cell y_c(t) = y_out (2σ(z) − 1)                                     (eq. 7, h in [−1, 1])
//!  out  v(t)   = [ x(t) | y_c(t) | y_h(t) | 1 ],  A(s, a_k) = W_o[k] · v(t)   (eq. 8, linear)
//! ```
//!
//! Eq. 4 writes every net input from activations at t−1; here the current input x(t) feeds
//! the gates, cells and hidden units at once (the usual reading: the input layer has no delay),
//! and recurrent connections come from the cells' and hidden units' previous outputs.
//!
//! # Gradients: LSTM's truncated RTRL (Hochreiter & Schmidhuber 1997, Gers et al. 2000)
//!
//! Recurrent paths are cut in the partials: y_c(t−1) and y_h(t−1) in u(t) count as inputs.
//! What remains is exact:
//! - output weights: ∂A_K/∂W_o[K, m] = v_m;
//! - hidden and output-gate weights: one step, ∂A_K/∂W_h[h, m] = W_o[K, h] y_h(1−y_h) u_m,
//!   ∂A_K/∂W_out[j, m] = W_o[K, j] h(z_j) y_out(1−y_out) u_m;
//! - weights into cell j's input, input gate and forget gate: forward partials of the CEC,
//!   carried along the self-connection (the only path kept through time),
//!   `dz_j/dw(t) = y_φ_j(t) dz_j/dw(t−1) + ∂[y_in g]/∂w + z_j(t−1) ∂y_φ/∂w`, then
//!   ∂A_K/∂w = W_o[K, j] y_out h'(z_j) dz_j/dw.
//!
//! # Layout
//!
//! All weights live in one row-major buffer; each row holds one unit's incoming weights over a
//! source vector padded with zeros to a multiple of 8 lanes (so loops vectorize):
//! rows `[in × C | φ × C | c × C | out × C | hidden × H | outputs × K]`, row length `stride`.
//! The traces have the same layout, the partials hold the first `3C` rows.

/// Lanes the row buffers are padded to.
const LANES: usize = 8;

#[inline]
fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// e^x for f32, branch-free so loops over slices vectorize (libm's `expf` is a call per value
/// and was most of the forward pass). Cody–Waite range reduction x = n ln2 + r, |r| ≤ ln2/2,
/// and a degree-6 polynomial for e^r: relative error below 3e-7 on [−87, 88] (tested against
/// `f32::exp`); inputs outside are clamped, which sigmoids do not notice.
#[inline]
fn exp(x: f32) -> f32 {
    let x = x.clamp(EXP_CLAMP.0, EXP_CLAMP.1);
    let big = x * EXP_LOG2E + EXP_ROUND;
    let n = big - EXP_ROUND;
    let r = (x - n * EXP_LN2_HI) - n * EXP_LN2_LO;
    let [c1, c2, c3, c4, c5, c6] = EXP_POLY;
    let p = 1.0 + r * (c1 + r * (c2 + r * (c3 + r * (c4 + r * (c5 + r * c6)))));
    // 2^n from the integer in `big`'s mantissa.
    let scale = f32::from_bits(((big.to_bits() as i32 - 0x4B40_0000 + 127) << 23) as u32);
    p * scale
}

// The constants of [`exp`], shared with the C export (`export_c.rs`), which must compute the
// same bits.
pub(crate) const EXP_CLAMP: (f32, f32) = (-87.0, 88.0);
pub(crate) const EXP_LOG2E: f32 = std::f32::consts::LOG2_E;
pub(crate) const EXP_LN2_HI: f32 = 0.693_359_4;
pub(crate) const EXP_LN2_LO: f32 = -2.121_944_4e-4;
/// 1.5 · 2^23: adding it rounds to an integer held in the low mantissa bits.
pub(crate) const EXP_ROUND: f32 = 12_582_912.0;
/// e^r ≈ 1 + r(c1 + r(c2 + …)).
pub(crate) const EXP_POLY: [f32; 6] = [
    1.0,
    0.5,
    1.666_666_6e-1,
    4.166_579_6e-2,
    8.333_452e-3,
    1.398_2e-3,
];

/// In place: every value becomes its logistic sigmoid.
#[inline]
fn sigmoid_slice(xs: &mut [f32]) {
    for x in xs {
        *x = sigmoid(*x);
    }
}

/// Dot product of two equally long, `LANES`-padded slices, with lane-wise accumulators so the
/// loop vectorizes without reassociating floats.
#[inline]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; LANES];
    for (ca, cb) in a.chunks_exact(LANES).zip(b.chunks_exact(LANES)) {
        for i in 0..LANES {
            acc[i] += ca[i] * cb[i];
        }
    }
    let s4 = [
        acc[0] + acc[4],
        acc[1] + acc[5],
        acc[2] + acc[6],
        acc[3] + acc[7],
    ];
    (s4[0] + s4[2]) + (s4[1] + s4[3])
}

/// Below this magnitude decayed traces and partials are set to zero: left alone they sink into
/// subnormal floats within a few hundred steps of decay, which are ~100× slower on x86.
const FLUSH: f32 = 1e-30;

/// `y = d·y + a·x` over equally long slices, flushing tiny results to zero.
#[inline]
fn decay_axpy(y: &mut [f32], d: f32, a: f32, x: &[f32]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        let v = d * *yi + a * xi;
        *yi = if v.abs() < FLUSH { 0.0 } else { v };
    }
}

/// The LSTM network: weights, the per-episode activations and partials, and the eligibility
/// traces. [`crate::RlLstm`] drives it; it is public so the cost of each phase of a learning
/// iteration can be measured on its own.
#[derive(Debug, Clone)]
pub struct Lstm {
    n_in: usize,
    cells: usize,
    hidden: usize,
    n_out: usize,
    /// Real source length `n_in + cells + hidden + 1`.
    src_len: usize,
    /// Padded row length.
    stride: usize,
    /// Weights, `rows() × stride`.
    w: Vec<f32>,
    /// Eligibility traces, same layout as `w`.
    e: Vec<f32>,
    /// CEC partials `dz_j/dw` for the in, φ and c rows: `3C × stride`.
    p: Vec<f32>,
    /// Source vector u(t) (padded). `u[n_in..n_in+C+H]` holds y_c(t−1), y_h(t−1) until the
    /// next forward pass overwrites them.
    u: Vec<f32>,
    /// Output source v(t) = [x, y_c(t), y_h(t), 1] (padded).
    v: Vec<f32>,
    /// Net inputs of the 4C + H gate/cell/hidden rows, then their logistic activations.
    act: Vec<f32>,
    z: Vec<f32>,
    z_prev: Vec<f32>,
    /// σ(z), kept for h'(z).
    sz: Vec<f32>,
    /// Outputs A(s, a_k).
    out: Vec<f32>,
    /// Per-row gradient coefficient for the chosen output (see [`Lstm::prepare_gradient`]).
    coef: Vec<f32>,
    /// The output whose gradient `coef` holds.
    coef_k: usize,
}

impl Lstm {
    /// A network with `n_in` inputs, `cells` memory cells, `hidden` hidden units and `n_out`
    /// linear outputs, all weights zero and the episode state reset.
    pub fn zeros(n_in: usize, cells: usize, hidden: usize, n_out: usize) -> Self {
        let src_len = n_in + cells + hidden + 1;
        let stride = src_len.div_ceil(LANES) * LANES;
        let rows = 4 * cells + hidden + n_out;
        let mut net = Self {
            n_in,
            cells,
            hidden,
            n_out,
            src_len,
            stride,
            w: vec![0.0; rows * stride],
            e: vec![0.0; rows * stride],
            p: vec![0.0; 3 * cells * stride],
            u: vec![0.0; stride],
            v: vec![0.0; stride],
            act: vec![0.0; 4 * cells + hidden],
            z: vec![0.0; cells],
            z_prev: vec![0.0; cells],
            sz: vec![0.5; cells],
            out: vec![0.0; n_out],
            coef: vec![0.0; 4 * cells + hidden],
            coef_k: 0,
        };
        net.reset_state();
        net
    }

    /// Number of inputs.
    pub fn n_in(&self) -> usize {
        self.n_in
    }
    /// Number of memory cells.
    pub fn cells(&self) -> usize {
        self.cells
    }
    /// Number of hidden units.
    pub fn hidden(&self) -> usize {
        self.hidden
    }
    /// Number of outputs (actions).
    pub fn n_out(&self) -> usize {
        self.n_out
    }
    /// Number of units with incoming weights: `4·cells + hidden + n_out`.
    pub fn rows(&self) -> usize {
        4 * self.cells + self.hidden + self.n_out
    }
    /// Number of weights (without padding): `rows() · (n_in + cells + hidden + 1)`.
    pub fn n_weights(&self) -> usize {
        self.rows() * self.src_len
    }
    /// Length of the source vector each unit sees: `n_in + cells + hidden + 1`.
    pub fn source_len(&self) -> usize {
        self.src_len
    }

    /// The weights with each row padded to [`Lstm::stride`] (what [`Lstm::forward`] reads).
    pub(crate) fn padded_weights(&self) -> &[f32] {
        &self.w
    }

    /// Padded row length: `source_len()` rounded up to a multiple of 8 lanes.
    pub(crate) fn stride(&self) -> usize {
        self.stride
    }

    /// Index of the bias column in every row.
    pub(crate) fn bias_col(&self) -> usize {
        self.src_len - 1
    }

    /// The weight row of unit `row` (real columns only).
    pub(crate) fn row(&self, row: usize) -> &[f32] {
        &self.w[row * self.stride..row * self.stride + self.src_len]
    }

    /// Mutable weight row of unit `row` (real columns only).
    pub(crate) fn row_mut(&mut self, row: usize) -> &mut [f32] {
        let s = self.stride;
        let n = self.src_len;
        &mut self.w[row * s..row * s + n]
    }

    /// Row index of the first unit of each group.
    pub(crate) const fn group_row(cells: usize, hidden: usize, group: Group) -> usize {
        match group {
            Group::InputGate => 0,
            Group::ForgetGate => cells,
            Group::CellInput => 2 * cells,
            Group::OutputGate => 3 * cells,
            Group::Hidden => 4 * cells,
            Group::Output => 4 * cells + hidden,
        }
    }

    /// The weights without padding, row after row (the checkpoint form).
    pub fn weights(&self) -> Vec<f32> {
        (0..self.rows())
            .flat_map(|r| self.row(r).to_vec())
            .collect()
    }

    /// Sets the weights from the form [`Lstm::weights`] returns. Panics on a wrong length.
    pub fn set_weights(&mut self, weights: &[f32]) {
        assert_eq!(weights.len(), self.n_weights(), "weight count");
        for (r, chunk) in weights.chunks_exact(self.src_len).enumerate() {
            self.row_mut(r).copy_from_slice(chunk);
        }
    }

    /// Resets the episode state: activations, CEC states, partials and traces to zero.
    pub fn reset_state(&mut self) {
        self.u.fill(0.0);
        self.v.fill(0.0);
        let bias = self.bias_col();
        self.u[bias] = 1.0;
        self.v[bias] = 1.0;
        self.z.fill(0.0);
        self.z_prev.fill(0.0);
        self.sz.fill(0.5);
        self.p.fill(0.0);
        self.e.fill(0.0);
        self.out.fill(0.0);
    }

    /// The input part of the source vector, to be filled before [`Lstm::forward`].
    pub fn input_mut(&mut self) -> &mut [f32] {
        &mut self.u[..self.n_in]
    }

    /// The outputs A(s, a_k) of the last forward pass.
    pub fn outputs(&self) -> &[f32] {
        &self.out
    }

    /// CEC states z(t) of the last forward pass.
    pub fn cell_states(&self) -> &[f32] {
        &self.z
    }

    /// Forward pass (eq. 4–8) with the input already in [`Lstm::input_mut`]: advances the
    /// recurrent state by one step and computes the outputs.
    pub fn forward(&mut self) {
        let (c, h, s) = (self.cells, self.hidden, self.stride);
        let n_in = self.n_in;
        // Recurrent part of u(t) = outputs at t−1, which v still holds.
        self.u[n_in..n_in + c + h].copy_from_slice(&self.v[n_in..n_in + c + h]);
        let gate_rows = 4 * c + h;
        for r in 0..gate_rows {
            self.act[r] = dot(&self.w[r * s..(r + 1) * s], &self.u);
        }
        sigmoid_slice(&mut self.act);
        std::mem::swap(&mut self.z, &mut self.z_prev);
        for j in 0..c {
            let y_in = self.act[j];
            let y_fg = self.act[c + j];
            let g = 4.0 * self.act[2 * c + j] - 2.0;
            self.z[j] = y_fg * self.z_prev[j] + y_in * g;
        }
        self.sz.copy_from_slice(&self.z);
        sigmoid_slice(&mut self.sz);
        for j in 0..c {
            let y_out = self.act[3 * c + j];
            self.v[n_in + j] = y_out * (2.0 * self.sz[j] - 1.0);
        }
        self.v[..n_in].copy_from_slice(&self.u[..n_in]);
        self.v[n_in + c..n_in + c + h].copy_from_slice(&self.act[4 * c..4 * c + h]);
        let o0 = gate_rows;
        for k in 0..self.n_out {
            let r = o0 + k;
            self.out[k] = dot(&self.w[r * s..(r + 1) * s], &self.v);
        }
    }

    /// Advances the CEC partials dz_j/dw for the weights into cell j's input gate, forget gate
    /// and cell input by the last forward step (recurrent paths cut).
    pub fn update_partials(&mut self) {
        let (c, s) = (self.cells, self.stride);
        for j in 0..c {
            let y_in = self.act[j];
            let y_fg = self.act[c + j];
            let sc = self.act[2 * c + j];
            let g = 4.0 * sc - 2.0;
            let a_in = g * y_in * (1.0 - y_in);
            let a_fg = self.z_prev[j] * y_fg * (1.0 - y_fg);
            let a_c = y_in * 4.0 * sc * (1.0 - sc);
            for (group, a) in [(0, a_in), (1, a_fg), (2, a_c)] {
                let r = group * c + j;
                decay_axpy(&mut self.p[r * s..(r + 1) * s], y_fg, a, &self.u);
            }
        }
    }

    /// Computes, from the last forward pass and the current weights, the per-unit factors of
    /// ∂A_k/∂w (the gradient of output `k`), for [`Lstm::accumulate_traces`] and
    /// [`Lstm::gradient`].
    pub fn prepare_gradient(&mut self, k: usize) {
        let (c, h, s, n_in) = (self.cells, self.hidden, self.stride, self.n_in);
        let wk = &self.w[(4 * c + h + k) * s..(4 * c + h + k + 1) * s];
        for j in 0..c {
            let b = wk[n_in + j];
            let y_out = self.act[3 * c + j];
            let sz = self.sz[j];
            let hz = 2.0 * sz - 1.0;
            let dz = b * y_out * 2.0 * sz * (1.0 - sz);
            self.coef[j] = dz;
            self.coef[c + j] = dz;
            self.coef[2 * c + j] = dz;
            self.coef[3 * c + j] = b * hz * y_out * (1.0 - y_out);
        }
        for i in 0..h {
            let y = self.act[4 * c + i];
            self.coef[4 * c + i] = wk[n_in + c + i] * y * (1.0 - y);
        }
        self.coef_k = k;
    }

    /// `target = decay · target + ∂A_k/∂w` for the `k` of the last [`Lstm::prepare_gradient`].
    fn add_gradient(&self, target: &mut [f32], decay: f32) {
        let (c, h, s) = (self.cells, self.hidden, self.stride);
        let (cell_rows, rest) = target.split_at_mut(3 * c * s);
        for (r, (t, p)) in cell_rows
            .chunks_exact_mut(s)
            .zip(self.p.chunks_exact(s))
            .enumerate()
        {
            decay_axpy(t, decay, self.coef[r], p);
        }
        let (one_step, outputs) = rest.split_at_mut((c + h) * s);
        for (i, t) in one_step.chunks_exact_mut(s).enumerate() {
            decay_axpy(t, decay, self.coef[3 * c + i], &self.u);
        }
        for (k, t) in outputs.chunks_exact_mut(s).enumerate() {
            if k == self.coef_k {
                decay_axpy(t, decay, 1.0, &self.v);
            } else {
                t.iter_mut().for_each(|x| {
                    let v = *x * decay;
                    *x = if v.abs() < FLUSH { 0.0 } else { v };
                });
            }
        }
    }

    /// Eligibility traces, eq. 11: `e = decay · e + ∂A_k/∂w` (decay = γλ), with `k` the output
    /// of the last [`Lstm::prepare_gradient`].
    pub fn accumulate_traces(&mut self, decay: f32) {
        let mut e = std::mem::take(&mut self.e);
        self.add_gradient(&mut e, decay);
        self.e = e;
    }

    /// Weight update, eq. 10: `w += step · e` (step = α E_TD).
    pub fn apply_update(&mut self, step: f32) {
        for (w, e) in self.w.iter_mut().zip(&self.e) {
            *w += step * e;
        }
    }

    /// ∂A_k/∂w (truncated RTRL) in the [`Lstm::weights`] layout, for the `k` of the last
    /// [`Lstm::prepare_gradient`].
    pub fn gradient(&self) -> Vec<f32> {
        let mut g = vec![0.0; self.w.len()];
        self.add_gradient(&mut g, 0.0);
        g.chunks_exact(self.stride)
            .flat_map(|r| r[..self.src_len].to_vec())
            .collect()
    }

    /// Overwrites the recurrent part of the next step's source (y_c(t−1), y_h(t−1)), so tests
    /// can hold the recurrent inputs at recorded values.
    #[cfg(test)]
    pub(crate) fn set_recurrent(&mut self, rec: &[f32]) {
        let n = self.n_in;
        let m = self.cells + self.hidden;
        self.v[n..n + m].copy_from_slice(rec);
    }

    /// The recurrent outputs (y_c(t), y_h(t)) of the last forward pass.
    #[cfg(test)]
    pub(crate) fn recurrent(&self) -> Vec<f32> {
        let n = self.n_in;
        self.v[n..n + self.cells + self.hidden].to_vec()
    }
}

/// The network's weights in [`engram_plugin::advantage::Episode::learn`]: the update and the
/// traces of eq. 10–11, with the gradient of the last [`Lstm::prepare_gradient`].
impl engram_plugin::advantage::Traces for Lstm {
    fn apply_update(&mut self, step: f32) {
        Lstm::apply_update(self, step);
    }

    fn accumulate_traces(&mut self, decay: f32) {
        Lstm::accumulate_traces(self, decay);
    }
}

/// The unit groups, in row order.
// The library names only the gate groups; the gradient tests walk all of them.
#[cfg_attr(not(test), allow(dead_code))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Group {
    InputGate,
    ForgetGate,
    CellInput,
    OutputGate,
    Hidden,
    Output,
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_net(seed: u64, n_in: usize, c: usize, h: usize, k: usize, range: f32) -> Lstm {
        let mut net = Lstm::zeros(n_in, c, h, k);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let w: Vec<f32> = (0..net.n_weights())
            .map(|_| rng.random_range(-range..range))
            .collect();
        net.set_weights(&w);
        // Forget gates fairly open so the CEC path through time matters.
        let fg = Lstm::group_row(c, h, Group::ForgetGate);
        let bias = net.bias_col();
        for j in 0..c {
            net.row_mut(fg + j)[bias] += 1.5;
        }
        net
    }

    fn inputs(seed: u64, n_in: usize, steps: usize) -> Vec<Vec<f32>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..steps)
            .map(|_| (0..n_in).map(|_| rng.random_range(-1.0..1.0)).collect())
            .collect()
    }

    /// Runs `xs` through `net` from a reset state. With `recorded`, the recurrent inputs of
    /// every step are held at the recorded values (the recurrent paths cut).
    fn run(net: &mut Lstm, xs: &[Vec<f32>], recorded: Option<&[Vec<f32>]>) -> Vec<Vec<f32>> {
        net.reset_state();
        let mut rec = Vec::new();
        for (t, x) in xs.iter().enumerate() {
            if let Some(r) = recorded {
                net.set_recurrent(&r[t]);
            }
            rec.push(net.recurrent());
            net.input_mut().copy_from_slice(x);
            net.forward();
            net.update_partials();
        }
        rec
    }

    /// Central finite difference of output `k` after the sequence, per weight, with the
    /// recurrent inputs held at `recorded`. In f64 would be nicer; f32 with a moderate eps is
    /// accurate to ~1e-4 here.
    fn finite_difference(
        net: &Lstm,
        xs: &[Vec<f32>],
        recorded: &[Vec<f32>],
        k: usize,
        idx: usize,
    ) -> f32 {
        let eps = 1e-2f32;
        let base = net.weights();
        let eval = |delta: f32| {
            let mut n = net.clone();
            let mut w = base.clone();
            w[idx] += delta;
            n.set_weights(&w);
            run(&mut n, xs, Some(recorded));
            n.outputs()[k]
        };
        (eval(eps) - eval(-eps)) / (2.0 * eps)
    }

    fn assert_close(analytic: f32, numeric: f32, what: &str) {
        let tol = 2e-3 + 2e-3 * numeric.abs().max(analytic.abs());
        assert!(
            (analytic - numeric).abs() <= tol,
            "{what}: analytic {analytic}, finite difference {numeric}"
        );
    }

    fn check_rows(seed: u64, steps: usize, groups: &[Group]) {
        let (n_in, c, h, k) = (3, 3, 2, 3);
        let mut net = random_net(seed, n_in, c, h, k, 0.8);
        let xs = inputs(seed + 100, n_in, steps);
        let recorded = run(&mut net, &xs, None);
        for out in 0..k {
            net.prepare_gradient(out);
            let grad = net.gradient();
            let u = net.source_len();
            for &group in groups {
                let first = Lstm::group_row(c, h, group);
                let count = match group {
                    Group::Hidden => h,
                    Group::Output => k,
                    _ => c,
                };
                for r in first..first + count {
                    for m in 0..u {
                        let idx = r * u + m;
                        let fd = finite_difference(&net, &xs, &recorded, out, idx);
                        assert_close(
                            grad[idx],
                            fd,
                            &format!("{group:?} row {r} col {m} output {out} after {steps} steps"),
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn output_weight_gradients_match_finite_differences() {
        check_rows(1, 4, &[Group::Output]);
    }

    #[test]
    fn hidden_and_output_gate_gradients_match_finite_differences() {
        check_rows(2, 4, &[Group::Hidden, Group::OutputGate]);
    }

    #[test]
    fn cell_state_partials_match_finite_differences_over_a_sequence() {
        // Cell inputs, input gates and forget gates: the CEC partials carried over 8 steps
        // equal the derivative of the network with its recurrent inputs held fixed.
        check_rows(
            3,
            8,
            &[Group::InputGate, Group::ForgetGate, Group::CellInput],
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(8))]

        #[test]
        fn truncated_gradients_match_finite_differences_for_any_seed_and_length(
            seed in 10u64..10_000, steps in 1usize..12,
        ) {
            check_rows(
                seed,
                steps,
                &[Group::InputGate, Group::ForgetGate, Group::CellInput, Group::OutputGate,
                  Group::Hidden, Group::Output],
            );
        }
    }

    #[test]
    fn gradients_with_recurrence_differ_from_the_truncated_ones() {
        // The test above could pass vacuously if the recurrent inputs did not matter;
        // with them free, the finite difference differs from the truncated gradient.
        let (n_in, c, h, k) = (3, 3, 2, 3);
        let mut net = random_net(4, n_in, c, h, k, 0.8);
        let xs = inputs(104, n_in, 8);
        run(&mut net, &xs, None);
        net.prepare_gradient(0);
        let grad = net.gradient();
        let base = net.weights();
        let eps = 1e-2;
        let mut max_diff = 0.0f32;
        for idx in 0..3 * c * net.source_len() {
            let eval = |d: f32| {
                let mut n = net.clone();
                let mut w = base.clone();
                w[idx] += d;
                n.set_weights(&w);
                run(&mut n, &xs, None);
                n.outputs()[0]
            };
            let fd = (eval(eps) - eval(-eps)) / (2.0 * eps);
            max_diff = max_diff.max((fd - grad[idx]).abs());
        }
        assert!(max_diff > 1e-3, "max difference {max_diff}");
    }

    #[test]
    fn traces_decay_and_accumulate() {
        let mut net = random_net(5, 2, 2, 1, 2, 0.5);
        net.input_mut().copy_from_slice(&[1.0, -0.5]);
        net.forward();
        net.update_partials();
        net.prepare_gradient(1);
        let g1 = net.gradient();
        net.accumulate_traces(0.5);
        net.input_mut().copy_from_slice(&[0.3, 0.2]);
        net.forward();
        net.update_partials();
        net.prepare_gradient(0);
        let g2 = net.gradient();
        net.accumulate_traces(0.5);
        let e: Vec<f32> = net
            .e
            .chunks_exact(net.stride)
            .flat_map(|r| r[..net.src_len].to_vec())
            .collect();
        for i in 0..e.len() {
            assert!((e[i] - (0.5 * g1[i] + g2[i])).abs() < 1e-6, "trace {i}");
        }
        // The update moves every weight by step · trace.
        let before = net.weights();
        net.apply_update(0.1);
        let after = net.weights();
        for i in 0..e.len() {
            assert!((after[i] - before[i] - 0.1 * e[i]).abs() < 1e-6);
        }
    }

    #[test]
    fn long_decay_flushes_to_zero_instead_of_going_subnormal() {
        let mut net = random_net(7, 3, 2, 1, 2, 0.5);
        net.input_mut().copy_from_slice(&[1.0, 0.0, 0.0]);
        net.forward();
        net.update_partials();
        net.prepare_gradient(0);
        net.accumulate_traces(0.5);
        net.input_mut().copy_from_slice(&[0.0, 0.0, 0.0]);
        // Output 1's trace row only decays (0.5 per step): it crosses the subnormal range
        // (1e-38 .. 1e-45) around step 130.
        let sub = |v: &[f32]| v.iter().filter(|x| x.is_subnormal()).count();
        for step in 0..200 {
            net.forward();
            net.update_partials();
            net.accumulate_traces(0.5);
            assert_eq!((sub(&net.e), sub(&net.p)), (0, 0), "step {step}");
        }
    }

    #[test]
    fn fast_exp_matches_std_exp() {
        let mut worst = 0.0f32;
        let mut x = -87.0f32;
        while x < 88.0 {
            let rel = ((exp(x) - x.exp()) / x.exp()).abs();
            worst = worst.max(rel);
            x += 0.001_37;
        }
        assert!(worst < 3e-7, "worst relative error {worst}");
        assert_eq!(exp(0.0), 1.0);
        assert!(exp(-1000.0) >= 0.0 && exp(-1000.0) < 1e-37);
        assert!(exp(1000.0).is_finite());
        assert_eq!(sigmoid(-1000.0), 0.0f32.max(sigmoid(-1000.0)));
        assert!((sigmoid(0.0) - 0.5).abs() < 1e-7);
    }

    #[test]
    fn padding_columns_stay_zero() {
        let mut net = random_net(6, 3, 2, 1, 2, 0.5);
        for _ in 0..5 {
            net.input_mut().copy_from_slice(&[1.0, 0.0, 0.5]);
            net.forward();
            net.update_partials();
            net.prepare_gradient(0);
            net.accumulate_traces(0.9);
            net.apply_update(0.5);
        }
        for r in net.w.chunks_exact(net.stride) {
            assert!(r[net.src_len..].iter().all(|&x| x == 0.0));
        }
    }
}

//! [`Columns`]: vectors stored component-major, so the squared distances from one point to
//! many vectors are computed [`LANES`] vectors at a time.
//!
//! Layout (`stride` = the vector count rounded up to a multiple of [`LANES`]):
//! ```text
//! data[c * stride + i] = component c of vector i     (padding lanes hold NaN)
//! ```
//! One lane per vector, one running sum per lane, the components added in order: each lane's
//! sum is the same float, bit for bit, as the sequential sum `((d0² + d1²) + d2²) + …` of that
//! vector alone — which is what [`crate::sq_dist`] computes for fewer than its 16 lanes of
//! components. So the extractor uses `Columns` only below that width
//! ([`NARROW_BELOW`]); the compiler vectorizes the lane loop with baseline SSE2 (no
//! reassociation is needed: the lanes are independent sums).

/// Vectors per block: two SSE registers of f32, enough independent sums to hide the add
/// latency at 5 components.
pub(crate) const LANES: usize = 8;

/// Components below which [`crate::sq_dist`] is a plain sequential sum (its 16 accumulators
/// stay zero), so a lane of [`Columns`] computes the same value bit for bit.
pub(crate) const NARROW_BELOW: usize = 16;

/// `len` vectors of `dim` components, component-major with a padded stride.
#[derive(Debug, Clone)]
pub(crate) struct Columns {
    dim: usize,
    len: usize,
    stride: usize,
    data: Vec<f32>,
}

impl Columns {
    /// An empty set of `dim`-component vectors.
    pub(crate) fn new(dim: usize) -> Self {
        Self {
            dim,
            len: 0,
            stride: 0,
            data: Vec::new(),
        }
    }

    /// The `rows.len() / dim` vectors of the row-major `rows`.
    pub(crate) fn from_rows(dim: usize, rows: &[f32]) -> Self {
        let mut c = Self::new(dim);
        c.reserve(rows.len() / dim);
        for row in rows.chunks_exact(dim) {
            c.push(row);
        }
        c
    }

    /// The padded stride: the length `sq_dists` writes.
    pub(crate) fn stride(&self) -> usize {
        self.stride
    }

    /// Makes room for `count` vectors in all (allocates only when the stride grows).
    fn reserve(&mut self, count: usize) {
        let stride = count.div_ceil(LANES) * LANES;
        if stride <= self.stride {
            return;
        }
        let mut data = vec![f32::NAN; self.dim * stride];
        for c in 0..self.dim {
            let (old, new) = (c * self.stride, c * stride);
            data[new..new + self.len].copy_from_slice(&self.data[old..old + self.len]);
        }
        self.data = data;
        self.stride = stride;
    }

    /// Appends vector `v` (`dim` components).
    pub(crate) fn push(&mut self, v: &[f32]) {
        // Grow by doubling so a growing set reallocates O(log n) times.
        if self.len == self.stride {
            self.reserve((self.len * 2).max(LANES));
        }
        self.len += 1;
        self.set(self.len - 1, v);
    }

    /// Overwrites vector `i` (`i < len`) with `v`.
    #[inline]
    pub(crate) fn set(&mut self, i: usize, v: &[f32]) {
        debug_assert!(i < self.len && v.len() == self.dim);
        for (c, &x) in v.iter().enumerate() {
            self.data[c * self.stride + i] = x;
        }
    }

    /// Component `c` of vector `i`.
    #[cfg(test)]
    fn get(&self, i: usize, c: usize) -> f32 {
        self.data[c * self.stride + i]
    }

    /// `out[i]` = the squared distance from `x` to vector `i` for every `i < len` (NaN in the
    /// padding lanes up to `stride`), each summed over the components in order.
    #[inline]
    pub(crate) fn sq_dists(&self, x: &[f32], out: &mut [f32]) {
        debug_assert_eq!(x.len(), self.dim);
        let out = &mut out[..self.stride];
        for (b, block) in out.chunks_exact_mut(LANES).enumerate() {
            let mut acc = [0.0f32; LANES];
            for (col, &xc) in self.data[b * LANES..]
                .chunks(self.stride)
                .zip(x)
                .map(|(col, xc)| (&col[..LANES], xc))
            {
                for k in 0..LANES {
                    let d = xc - col[k];
                    acc[k] += d * d;
                }
            }
            block.copy_from_slice(&acc);
        }
    }

    /// Index and squared distance of the vector nearest to `x` (lowest index on ties), with
    /// `scratch` (at least `stride` long) for the distances; `None` when empty.
    #[inline]
    pub(crate) fn nearest(&self, x: &[f32], scratch: &mut [f32]) -> Option<(usize, f32)> {
        if self.len == 0 {
            return None;
        }
        self.sq_dists(x, scratch);
        Some(argmin(&scratch[..self.len]))
    }
}

/// Index and value of the smallest of `d` (non-empty, no NaN): the first on ties, as a
/// sequential `if x < best` scan finds it.
#[inline]
fn argmin(d: &[f32]) -> (usize, f32) {
    // Per lane, the first smallest of its values (strict `<` over increasing indices); then
    // the smallest over the lanes, the lowest index among equals. Branch-free selects the
    // compiler turns into SSE2 compares and masks.
    let blocks = d.chunks_exact(LANES);
    let rest = blocks.remainder();
    let mut best = [f32::INFINITY; LANES];
    let mut index = [u32::MAX; LANES];
    let mut any = false;
    for (b, block) in blocks.enumerate() {
        if !any {
            best.copy_from_slice(block);
            for (k, i) in index.iter_mut().enumerate() {
                *i = k as u32;
            }
            any = true;
            continue;
        }
        let base = (b * LANES) as u32;
        for k in 0..LANES {
            let less = block[k] < best[k];
            best[k] = if less { block[k] } else { best[k] };
            index[k] = if less { base + k as u32 } else { index[k] };
        }
    }
    let mut w: Option<(usize, f32)> = None;
    if any {
        for k in 0..LANES {
            let (i, v) = (index[k] as usize, best[k]);
            if w.is_none_or(|(wi, wv)| v < wv || (v == wv && i < wi)) {
                w = Some((i, v));
            }
        }
    }
    let base = d.len() - rest.len();
    for (k, &v) in rest.iter().enumerate() {
        if w.is_none_or(|(_, wv)| v < wv) {
            w = Some((base + k, v));
        }
    }
    w.expect("argmin of a non-empty slice")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sq_dist;

    fn sequential_argmin(d: &[f32]) -> (usize, f32) {
        let mut best = (0, d[0]);
        for (i, &v) in d.iter().enumerate().skip(1) {
            if v < best.1 {
                best = (i, v);
            }
        }
        best
    }

    #[test]
    fn lanes_equal_sq_dist_bit_for_bit_below_its_width() {
        let mut seed = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            ((seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 3.0
        };
        for dim in 1..NARROW_BELOW {
            for count in [1usize, 3, 8, 9, 17, 64, 65] {
                let rows: Vec<f32> = (0..dim * count).map(|_| next()).collect();
                let cols = Columns::from_rows(dim, &rows);
                let x: Vec<f32> = (0..dim).map(|_| next()).collect();
                let mut out = vec![0.0; cols.stride()];
                cols.sq_dists(&x, &mut out);
                for (i, row) in rows.chunks_exact(dim).enumerate() {
                    assert_eq!(out[i].to_bits(), sq_dist(&x, row).to_bits(), "{dim} {i}");
                    assert_eq!(out[i].to_bits(), sq_dist(row, &x).to_bits());
                    for (c, &v) in row.iter().enumerate() {
                        assert_eq!(cols.get(i, c), v);
                    }
                }
                let (w, d) = cols.nearest(&x, &mut out).unwrap();
                let dists: Vec<f32> = rows.chunks_exact(dim).map(|r| sq_dist(&x, r)).collect();
                assert_eq!((w, d.to_bits()), {
                    let (i, v) = sequential_argmin(&dists);
                    (i, v.to_bits())
                });
            }
        }
    }

    #[test]
    fn argmin_takes_the_first_of_equals() {
        for len in 1..40 {
            for at in 0..len {
                for second in 0..len {
                    let mut d = vec![5.0f32; len];
                    d[at] = 1.0;
                    d[second] = 1.0;
                    assert_eq!(argmin(&d), (at.min(second), 1.0), "{len} {at} {second}");
                }
            }
            let d = vec![f32::INFINITY; len];
            assert_eq!(argmin(&d), (0, f32::INFINITY));
        }
    }
}

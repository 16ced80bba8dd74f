//! The learner's arithmetic: matrix products (matrixmultiply's `sgemm`), a vectorisable `tanh`, the tanh MLP
//! with its backward pass, and Adam. Row-major `f32` throughout; a batch is `rows × width`.

use quadgym_env_core::SimdLevel;

/// `c = a·b + beta·c` for row-major `a` (`m × k`, or `k × m` read transposed when `ta`), `b` (`k × n`, or
/// `n × k` when `tb`) and `c` (`m × n`).
///
/// # Panics
///
/// If a slice is shorter than its shape (a bug of the caller; the learner sizes every buffer from its shapes).
#[allow(clippy::too_many_arguments, clippy::cast_possible_wrap)]
pub(crate) fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    ta: bool,
    b: &[f32],
    tb: bool,
    beta: f32,
    c: &mut [f32],
) {
    assert!(
        a.len() >= m * k && b.len() >= k * n && c.len() >= m * n,
        "gemm: a buffer is shorter than its shape"
    );
    let (rsa, csa) = if ta { (1, m as isize) } else { (k as isize, 1) };
    let (rsb, csb) = if tb { (1, k as isize) } else { (n as isize, 1) };
    // SAFETY: the assert above bounds every index sgemm reads or writes: row i < m and column j < k of `a` lie at
    // i·rsa + j·csa < m·k, likewise for `b` (k × n) and `c` (m × n, rows of n); `c` does not alias `a` or `b`
    // (a unique borrow).
    #[allow(unsafe_code)]
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa,
            csa,
            b.as_ptr(),
            rsb,
            csb,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

/// `tanh(x)` to about 1e-7 absolute, written so that loops over it vectorise (no libm call): `1 - 2/(e^{2x} + 1)`
/// with `e^y` from `2^{round(y·log2 e)}` times a degree-6 polynomial of the remainder.
#[inline(always)]
pub(crate) fn tanh(x: f32) -> f32 {
    const SHIFT: f32 = 12_582_912.0; // 1.5·2^23: adding it rounds to an integer, held in the low mantissa bits
    let y = (2.0 * x).clamp(-20.0, 20.0);
    let t = y * std::f32::consts::LOG2_E + SHIFT;
    let n = t - SHIFT;
    let r = y - n * 0.693_145_75 - n * 1.428_606_8e-6; // y − n·ln 2 in two parts
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // 2^n from n's bits in `t` (integer arithmetic only, so that the loop vectorises; |n| ≤ 29).
    let scale = f32::from_bits((t.to_bits().wrapping_sub(SHIFT.to_bits()).wrapping_add(127)) << 23);
    1.0 - 2.0 / (p * scale + 1.0)
}

/// An element-wise kernel's body, written once, and its copies for the vector extensions env-core's
/// [`SimdLevel`] detects; every copy runs the same IEEE operations in the same order (Rust contracts nothing
/// into an FMA), so every level gives the same bits.
macro_rules! elementwise {
    ($name:ident, $avx2:ident, $avx512:ident, ($($arg:ident: $ty:ty),*), $body:block) => {
        #[inline(always)]
        fn body($($arg: $ty),*) $body
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx2($($arg: $ty),*) { body($($arg),*) }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f")]
        fn $avx512($($arg: $ty),*) { body($($arg),*) }
        pub(crate) fn $name($($arg: $ty),*) {
            match SimdLevel::detect() {
                // SAFETY: `SimdLevel::detect` picks Avx512 only where `is_x86_feature_detected!("avx512f")`.
                #[cfg(target_arch = "x86_64")]
                #[allow(unsafe_code)]
                SimdLevel::Avx512 => unsafe { $avx512($($arg),*) },
                // SAFETY: and Avx2 only where `is_x86_feature_detected!("avx2")`.
                #[cfg(target_arch = "x86_64")]
                #[allow(unsafe_code)]
                SimdLevel::Avx2 => unsafe { $avx2($($arg),*) },
                SimdLevel::Baseline => body($($arg),*),
            }
        }
    };
}

mod kernels {
    use super::{SimdLevel, tanh};

    /// Each row of `v` plus `b`, then tanh'd when `squash`.
    pub(crate) mod bias_tanh {
        use super::{SimdLevel, tanh};
        elementwise!(run, avx2, avx512, (v: &mut [f32], b: &[f32], squash: bool), {
            for row in v.chunks_exact_mut(b.len()) {
                if squash {
                    for (x, bias) in row.iter_mut().zip(b) {
                        *x = tanh(*x + bias);
                    }
                } else {
                    for (x, bias) in row.iter_mut().zip(b) {
                        *x += bias;
                    }
                }
            }
        });
    }

    pub(crate) mod tanh_backward {
        use super::SimdLevel;
        elementwise!(run, avx2, avx512, (delta: &mut [f32], h: &[f32]), {
            for (d, h) in delta.iter_mut().zip(h) {
                *d *= 1.0 - h * h;
            }
        });
    }
}

/// The shapes of a tanh MLP (`sizes[0]` inputs, hidden layers, `sizes.last()` linear outputs) and where each
/// layer's weights (`in × out`, row-major) and biases lie in the flat parameter vector.
#[derive(Debug, Clone)]
pub(crate) struct Mlp {
    sizes: Vec<usize>,
    offsets: Vec<usize>,
    len: usize,
}

/// The activations of one forward pass, kept for the backward pass: `acts[0]` the input, `acts[l]` the output of
/// layer `l` (tanh'd for hidden layers), and scratch for the gradients.
#[derive(Debug, Default, Clone)]
pub(crate) struct Tape {
    acts: Vec<Vec<f32>>,
    delta: Vec<f32>,
    delta_prev: Vec<f32>,
    rows: usize,
}

impl Mlp {
    pub(crate) fn new(sizes: Vec<usize>) -> Self {
        let mut offsets = Vec::with_capacity(sizes.len());
        let mut len = 0;
        for w in sizes.windows(2) {
            offsets.push(len);
            len += w[0] * w[1] + w[1];
        }
        Self {
            sizes,
            offsets,
            len,
        }
    }

    /// Layer `l`'s `(weights, biases)` in `params`.
    pub(crate) fn layer<'p>(&self, params: &'p [f32], l: usize) -> (&'p [f32], &'p [f32]) {
        let (i, o) = (self.sizes[l], self.sizes[l + 1]);
        params[self.offsets[l]..self.offsets[l] + i * o + o].split_at(i * o)
    }

    /// The number of parameters.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    pub(crate) fn outputs(&self) -> usize {
        self.sizes.last().copied().unwrap_or(0)
    }

    pub(crate) fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// torch's `nn.Linear` initialisation: weights and biases uniform in ±1/√fan_in.
    pub(crate) fn init(&self, params: &mut [f32], mut uniform: impl FnMut() -> f32) {
        for (l, w) in self.sizes.windows(2).enumerate() {
            let bound = 1.0 / (w[0] as f32).sqrt();
            for p in &mut params[self.offsets[l]..self.offsets[l] + w[0] * w[1] + w[1]] {
                *p = bound * (2.0 * uniform() - 1.0);
            }
        }
    }

    /// The forward pass over `rows` rows of `x`; the output is `tape.output()`.
    pub(crate) fn forward(&self, params: &[f32], x: &[f32], rows: usize, tape: &mut Tape) {
        let layers = self.sizes.len() - 1;
        tape.acts.resize(layers + 1, Vec::new());
        tape.rows = rows;
        tape.acts[0].clear();
        tape.acts[0].extend_from_slice(&x[..rows * self.sizes[0]]);
        for l in 0..layers {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = params[self.offsets[l]..].split_at(i * o);
            let (done, rest) = tape.acts.split_at_mut(l + 1);
            let out = &mut rest[0];
            out.resize(rows * o, 0.0);
            gemm(rows, i, o, &done[l], false, w, false, 0.0, out);
            kernels::bias_tanh::run(out, &b[..o], l + 1 < layers);
        }
    }

    /// The last forward pass's outputs, `rows × outputs`.
    #[allow(clippy::unused_self)] // read through the network that wrote the tape, as the other passes
    pub(crate) fn output<'t>(&self, tape: &'t Tape) -> &'t [f32] {
        tape.acts.last().map_or(&[], Vec::as_slice)
    }

    /// Adds to `grad` the gradient of the loss whose gradient with respect to the last forward pass's outputs is
    /// `d_out` (`rows × outputs`).
    pub(crate) fn backward(
        &self,
        params: &[f32],
        tape: &mut Tape,
        d_out: &[f32],
        grad: &mut [f32],
    ) {
        let layers = self.sizes.len() - 1;
        let rows = tape.rows;
        tape.delta.clear();
        tape.delta
            .extend_from_slice(&d_out[..rows * self.outputs()]);
        for l in (0..layers).rev() {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let (gw, gb) = grad[self.offsets[l]..].split_at_mut(i * o);
            // dW += inputᵀ · δ, db += Σ_rows δ
            gemm(i, rows, o, &tape.acts[l], true, &tape.delta, false, 1.0, gw);
            for row in tape.delta.chunks_exact(o) {
                for (g, d) in gb[..o].iter_mut().zip(row) {
                    *g += d;
                }
            }
            if l == 0 {
                break;
            }
            // δ_prev = (δ · Wᵀ) ⊙ (1 − h²), h the tanh'd input of this layer
            let w = &params[self.offsets[l]..self.offsets[l] + i * o];
            tape.delta_prev.resize(rows * i, 0.0);
            gemm(
                rows,
                o,
                i,
                &tape.delta,
                false,
                w,
                true,
                0.0,
                &mut tape.delta_prev,
            );
            kernels::tanh_backward::run(&mut tape.delta_prev, &tape.acts[l]);
            std::mem::swap(&mut tape.delta, &mut tape.delta_prev);
        }
    }
}

/// Adam (Kingma & Ba; torch's defaults β = (0.9, 0.999), ε = 1e-8) over one flat parameter vector.
#[derive(Debug, Clone)]
pub(crate) struct Adam {
    m: Vec<f32>,
    v: Vec<f32>,
    t: i32,
}

impl Adam {
    pub(crate) fn new(len: usize) -> Self {
        Self {
            m: vec![0.0; len],
            v: vec![0.0; len],
            t: 0,
        }
    }

    pub(crate) fn step(&mut self, params: &mut [f32], grad: &[f32], lr: f32) {
        const B1: f32 = 0.9;
        const B2: f32 = 0.999;
        self.t += 1;
        let c1 = 1.0 - B1.powi(self.t);
        let c2 = (1.0 - B2.powi(self.t)).sqrt();
        for (((p, g), m), v) in params
            .iter_mut()
            .zip(grad)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            *m = B1 * *m + (1.0 - B1) * g;
            *v = B2 * *v + (1.0 - B2) * g * g;
            *p -= lr * (*m / c1) / ((*v).sqrt() / c2 + 1e-8);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_matches_std() {
        let mut worst = 0.0_f32;
        for i in -40_000..=40_000 {
            let x = i as f32 * 2.5e-4;
            worst = worst.max((tanh(x) - x.tanh()).abs());
        }
        assert!(worst < 2e-7, "worst |tanh − std tanh| = {worst}");
        assert_eq!(tanh(50.0), 1.0);
        assert_eq!(tanh(-50.0), -1.0);
    }

    #[test]
    fn gemm_transposes() {
        // a = [[1, 2], [3, 4]] (2 × 2), b = [[5, 6, 7], [8, 9, 10]] (2 × 3)
        let a = [1.0, 2.0, 3.0, 4.0];
        let b = [5.0, 6.0, 7.0, 8.0, 9.0, 10.0];
        let mut c = [0.0; 6];
        gemm(2, 2, 3, &a, false, &b, false, 0.0, &mut c);
        assert_eq!(c, [21.0, 24.0, 27.0, 47.0, 54.0, 61.0]);
        let at = [1.0, 3.0, 2.0, 4.0]; // aᵀ stored
        let bt = [5.0, 8.0, 6.0, 9.0, 7.0, 10.0]; // bᵀ stored
        let mut c2 = [1.0; 6];
        gemm(2, 2, 3, &at, true, &bt, true, 1.0, &mut c2);
        assert_eq!(c2, [22.0, 25.0, 28.0, 48.0, 55.0, 62.0]);
    }

    /// The backward pass against central differences of the loss Σ out · d for a fixed d.
    #[test]
    fn backward_matches_finite_differences() {
        let mlp = Mlp::new(vec![3, 5, 4, 2]);
        let mut seed = 1_u32;
        let mut uniform = || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1 << 24) as f32
        };
        let mut params = vec![0.0; mlp.len()];
        mlp.init(&mut params, &mut uniform);
        let rows = 6;
        let x: Vec<f32> = (0..rows * 3).map(|_| 2.0 * uniform() - 1.0).collect();
        let d: Vec<f32> = (0..rows * 2).map(|_| 2.0 * uniform() - 1.0).collect();
        let mut tape = Tape::default();
        let loss = |p: &[f32], tape: &mut Tape| -> f64 {
            mlp.forward(p, &x, rows, tape);
            mlp.output(tape)
                .iter()
                .zip(&d)
                .map(|(o, d)| f64::from(o * d))
                .sum()
        };
        loss(&params, &mut tape);
        let mut grad = vec![0.0; mlp.len()];
        mlp.backward(&params, &mut tape, &d, &mut grad);
        for k in 0..mlp.len() {
            let mut p = params.clone();
            p[k] += 1e-2;
            let up = loss(&p, &mut tape);
            p[k] -= 2e-2;
            let down = loss(&p, &mut tape);
            let numeric = (up - down) / 2e-2;
            assert!(
                (numeric - f64::from(grad[k])).abs() < 2e-3 * (1.0 + numeric.abs()),
                "parameter {k}: backward {} against finite differences {numeric}",
                grad[k]
            );
        }
    }
}

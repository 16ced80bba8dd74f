//! Explicit Runge–Kutta integrators, defined by their Butcher tableaux as data.
//!
//! The plant input and the wind force are held constant over one physics step (zero-order hold), so a step is
//! the integration of an autonomous ODE `ẏ = f(y)` over `dt_secs`.

use serde::{Deserialize, Serialize};

/// A state that an explicit RK method can combine: `self + h · k`.
pub trait OdeState: Copy {
    /// Returns `self + h · k`, component-wise.
    #[must_use]
    fn add_scaled(&self, k: &Self, h: f64) -> Self;
}

/// An explicit Butcher tableau with `S` stages (the strictly lower-triangular part of `a` is used).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ButcherTableau<const S: usize> {
    /// Stage coefficients a_ij (only j < i is read).
    pub a: [[f64; S]; S],
    /// Weights b_i; they sum to 1.
    pub b: [f64; S],
    /// Nodes c_i (unused for autonomous systems; kept for completeness and documentation).
    pub c: [f64; S],
}

/// Classical fourth-order Runge–Kutta.
pub const RK4: ButcherTableau<4> = ButcherTableau {
    a: [
        [0.0, 0.0, 0.0, 0.0],
        [0.5, 0.0, 0.0, 0.0],
        [0.0, 0.5, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ],
    b: [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0],
    c: [0.0, 0.5, 0.5, 1.0],
};

/// Explicit (forward) Euler.
pub const EULER: ButcherTableau<1> = ButcherTableau {
    a: [[0.0]],
    b: [1.0],
    c: [0.0],
};

/// Which integrator a scenario uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    /// Classical RK4 (default).
    #[default]
    Rk4,
    /// Explicit Euler.
    Euler,
}

impl Integrator {
    /// One step of size `h` of `ẏ = f(y)` from `y`.
    #[inline]
    pub fn step<Y: OdeState>(self, y: &Y, h: f64, f: impl FnMut(&Y) -> Y) -> Y {
        match self {
            Self::Rk4 => explicit_rk_step(&RK4, y, h, f),
            Self::Euler => explicit_rk_step(&EULER, y, h, f),
        }
    }

    /// Order of accuracy of the method.
    pub fn order(self) -> u32 {
        match self {
            Self::Rk4 => 4,
            Self::Euler => 1,
        }
    }
}

/// One step of an explicit RK method given by `tableau`.
#[inline(always)]
#[allow(clippy::inline_always)] // the stage loop must unroll into the caller for the batched path
pub fn explicit_rk_step<Y: OdeState, const S: usize>(
    tableau: &ButcherTableau<S>,
    y: &Y,
    h: f64,
    mut f: impl FnMut(&Y) -> Y,
) -> Y {
    let mut k: [Y; S] = [*y; S];
    for i in 0..S {
        let mut yi = *y;
        for j in 0..i {
            let aij = tableau.a[i][j];
            if aij != 0.0 {
                yi = yi.add_scaled(&k[j], h * aij);
            }
        }
        k[i] = f(&yi);
    }
    let mut out = *y;
    for i in 0..S {
        out = out.add_scaled(&k[i], h * tableau.b[i]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Copy)]
    struct Scalar(f64);
    impl OdeState for Scalar {
        fn add_scaled(&self, k: &Self, h: f64) -> Self {
            Scalar(self.0 + h * k.0)
        }
    }

    #[test]
    fn tableaux_are_consistent() {
        for (b, c, a) in [(
            RK4.b.to_vec(),
            RK4.c.to_vec(),
            RK4.a.iter().map(|r| r.to_vec()).collect::<Vec<_>>(),
        )] {
            assert!((b.iter().sum::<f64>() - 1.0).abs() < 1e-15);
            for (i, row) in a.iter().enumerate() {
                assert!((row.iter().sum::<f64>() - c[i]).abs() < 1e-15);
            }
        }
        assert!((EULER.b.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn exponential_decay_orders() {
        // ẏ = −y, y(0) = 1, exact e^{−1} at t = 1.
        for integrator in [Integrator::Rk4, Integrator::Euler] {
            let err = |n: u32| {
                let h = 1.0 / f64::from(n);
                let mut y = Scalar(1.0);
                for _ in 0..n {
                    y = integrator.step(&y, h, |s| Scalar(-s.0));
                }
                (y.0 - (-1.0_f64).exp()).abs()
            };
            let ratio = err(20) / err(40);
            let expected = f64::from(2_u32.pow(integrator.order()));
            assert!(
                (ratio / expected - 1.0).abs() < 0.1,
                "{integrator:?}: ratio {ratio}"
            );
        }
    }
}

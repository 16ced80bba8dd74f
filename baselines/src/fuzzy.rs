//! A small fuzzy-inference module: membership functions, two-input rule tables, zero-order Sugeno inference
//! with singleton outputs, product or min AND, weighted-average defuzzification.
//!
//! The paper's Table 1 is data ([`paper_rule_table`]), not code.
//!
//! ```
//! use quadgym_baselines::fuzzy::{AndOperator, SugenoSystem, paper_rule_table};
//! // Outputs S, M, B = 49, 50, 51 (the paper's k_pz).
//! let flc = SugenoSystem::paper(paper_rule_table(), [49.0, 50.0, 51.0], AndOperator::Product).unwrap();
//! assert_eq!(flc.infer(0.0, 0.0), 50.0);   // (ZE, ZE) → M
//! assert_eq!(flc.infer(1.0, 1.0), 51.0);   // (PB, PB) → B
//! assert_eq!(flc.infer(1.0, -1.0), 49.0);  // (PB, NB) → S
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A membership function on the normalised universe.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum Membership {
    /// 0 at `left`, 1 at `peak`, 0 at `right`.
    Triangle {
        /// Left foot.
        left: f64,
        /// Peak.
        peak: f64,
        /// Right foot.
        right: f64,
    },
    /// 0 at `a`, 1 on `[b, c]`, 0 at `d`.
    Trapezoid {
        /// Left foot.
        a: f64,
        /// Left shoulder.
        b: f64,
        /// Right shoulder.
        c: f64,
        /// Right foot.
        d: f64,
    },
    /// 1 for x ≤ `full`, falling linearly to 0 at `zero` (> `full`).
    LeftShoulder {
        /// Below this, full membership.
        full: f64,
        /// At and above this, none.
        zero: f64,
    },
    /// 0 for x ≤ `zero`, rising linearly to 1 at `full` (> `zero`) and beyond.
    RightShoulder {
        /// At and below this, none.
        zero: f64,
        /// Above this, full membership.
        full: f64,
    },
}

impl Membership {
    /// The degree of membership of `x`, in [0, 1].
    #[inline]
    pub fn degree(&self, x: f64) -> f64 {
        let ramp = |x: f64, lo: f64, hi: f64| ((x - lo) / (hi - lo)).clamp(0.0, 1.0);
        match *self {
            Self::Triangle { left, peak, right } => {
                if x <= peak {
                    ramp(x, left, peak)
                } else {
                    1.0 - ramp(x, peak, right)
                }
            }
            Self::Trapezoid { a, b, c, d } => {
                if x <= b {
                    ramp(x, a, b)
                } else if x <= c {
                    1.0
                } else {
                    1.0 - ramp(x, c, d)
                }
            }
            Self::LeftShoulder { full, zero } => 1.0 - ramp(x, full, zero),
            Self::RightShoulder { zero, full } => ramp(x, zero, full),
        }
    }

    /// [`Self::degree`] of every lane of `x`: the same operations per lane, both sides of each comparison
    /// evaluated and one selected, so that the lanes vectorise and each equals `degree` to the last bit.
    #[inline(always)]
    #[allow(clippy::inline_always)] // inlined into the lane experts' target-feature copies
    pub fn degree_lanes<const N: usize>(&self, x: &[f64; N]) -> [f64; N] {
        let ramp = |x: f64, lo: f64, hi: f64| ((x - lo) / (hi - lo)).clamp(0.0, 1.0);
        let mut out = [0.0; N];
        match *self {
            Self::Triangle { left, peak, right } => {
                for l in 0..N {
                    let (up, down) = (ramp(x[l], left, peak), 1.0 - ramp(x[l], peak, right));
                    out[l] = if x[l] <= peak { up } else { down };
                }
            }
            Self::Trapezoid { a, b, c, d } => {
                for l in 0..N {
                    let (up, down) = (ramp(x[l], a, b), 1.0 - ramp(x[l], c, d));
                    let top = if x[l] <= c { 1.0 } else { down };
                    out[l] = if x[l] <= b { up } else { top };
                }
            }
            Self::LeftShoulder { full, zero } => {
                for l in 0..N {
                    out[l] = 1.0 - ramp(x[l], full, zero);
                }
            }
            Self::RightShoulder { zero, full } => {
                for l in 0..N {
                    out[l] = ramp(x[l], zero, full);
                }
            }
        }
        out
    }

    fn validate(&self) -> Result<()> {
        let ok = match *self {
            Self::Triangle { left, peak, right } => left < peak && peak < right,
            Self::Trapezoid { a, b, c, d } => a < b && b <= c && c < d,
            Self::LeftShoulder { full, zero } => full < zero,
            Self::RightShoulder { zero, full } => zero < full,
        };
        if ok {
            Ok(())
        } else {
            Err(Error::InvalidFuzzy {
                reason: format!("membership {self:?} needs strictly increasing break points"),
            })
        }
    }
}

/// The paper's five input sets NB, NM, ZE, PM, PB on [−1, 1]: peaks −1, −0.5, 0, 0.5, 1, 50 % overlap, NB and PB
/// saturating shoulders (so inputs beyond the universe keep full NB / PB membership).
pub fn five_sets() -> Vec<Membership> {
    vec![
        Membership::LeftShoulder {
            full: -1.0,
            zero: -0.5,
        },
        Membership::Triangle {
            left: -1.0,
            peak: -0.5,
            right: 0.0,
        },
        Membership::Triangle {
            left: -0.5,
            peak: 0.0,
            right: 0.5,
        },
        Membership::Triangle {
            left: 0.0,
            peak: 0.5,
            right: 1.0,
        },
        Membership::RightShoulder {
            zero: 0.5,
            full: 1.0,
        },
    ]
}

/// Most sets an input may have.
pub const MAX_SETS: usize = 16;

/// An output label: index into the singleton outputs `[S, M, B]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Level {
    /// Small: the `c` gain.
    S = 0,
    /// Medium: the `b` gain.
    M = 1,
    /// Big: the `a` gain.
    B = 2,
}

/// A rule table over two inputs: `rules[i][j]` is the output for set i of input A and set j of input B.
pub type RuleTable = Vec<Vec<Level>>;

/// The paper's Table 1, rows s (NB..PB), columns e (or ė), as printed.
pub fn paper_rule_table() -> RuleTable {
    use Level::{B, M, S};
    vec![
        vec![B, B, S, S, S],
        vec![B, B, S, S, S],
        vec![S, S, M, B, B],
        vec![S, S, B, B, B],
        vec![S, S, B, B, B],
    ]
}

/// How rule antecedents combine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AndOperator {
    /// μ_A · μ_B (default; smooth).
    #[default]
    Product,
    /// min(μ_A, μ_B).
    Min,
}

/// A zero-order Sugeno system with two inputs and singleton outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct SugenoSystem {
    sets_a: Vec<Membership>,
    sets_b: Vec<Membership>,
    rules: RuleTable,
    singletons: [f64; 3],
    and: AndOperator,
}

impl SugenoSystem {
    /// A system from parts.
    ///
    /// # Errors
    /// [`Error::InvalidFuzzy`] if the table does not match the set counts, a set is malformed or an output is not
    /// finite.
    pub fn new(
        sets_a: Vec<Membership>,
        sets_b: Vec<Membership>,
        rules: RuleTable,
        singletons: [f64; 3],
        and: AndOperator,
    ) -> Result<Self> {
        if sets_a.len() > MAX_SETS || sets_b.len() > MAX_SETS {
            return Err(Error::InvalidFuzzy {
                reason: format!(
                    "at most {MAX_SETS} sets per input, got {} and {}",
                    sets_a.len(),
                    sets_b.len()
                ),
            });
        }
        if rules.len() != sets_a.len() || rules.iter().any(|r| r.len() != sets_b.len()) {
            return Err(Error::InvalidFuzzy {
                reason: format!(
                    "rule table must be {}x{} (sets of input A x sets of input B)",
                    sets_a.len(),
                    sets_b.len()
                ),
            });
        }
        for m in sets_a.iter().chain(&sets_b) {
            m.validate()?;
        }
        if singletons.iter().any(|v| !v.is_finite()) {
            return Err(Error::InvalidFuzzy {
                reason: format!("singleton outputs must be finite, got {singletons:?}"),
            });
        }
        Ok(Self {
            sets_a,
            sets_b,
            rules,
            singletons,
            and,
        })
    }

    /// The paper's system: five sets on both inputs, `rules`, singletons `[S, M, B]`.
    ///
    /// # Errors
    /// As [`Self::new`].
    pub fn paper(rules: RuleTable, singletons: [f64; 3], and: AndOperator) -> Result<Self> {
        Self::new(five_sets(), five_sets(), rules, singletons, and)
    }

    /// The output for normalised inputs `a`, `b` (weighted average of the fired singletons). If no rule fires
    /// (impossible with the paper's sets, which cover the whole line), returns the M output.
    pub fn infer(&self, a: f64, b: f64) -> f64 {
        // Degrees of each input computed once (at most MAX_SETS sets, checked in `new`).
        let mut mu_b = [0.0; MAX_SETS];
        for (j, set_b) in self.sets_b.iter().enumerate() {
            mu_b[j] = set_b.degree(b);
        }
        let mut num = 0.0;
        let mut den = 0.0;
        for (i, set_a) in self.sets_a.iter().enumerate() {
            let mu_a = set_a.degree(a);
            if mu_a == 0.0 {
                continue;
            }
            for (j, &mu_b) in mu_b[..self.sets_b.len()].iter().enumerate() {
                if mu_b == 0.0 {
                    continue;
                }
                let w = match self.and {
                    AndOperator::Product => mu_a * mu_b,
                    AndOperator::Min => mu_a.min(mu_b),
                };
                num += w * self.singletons[self.rules[i][j] as usize];
                den += w;
            }
        }
        if den > 0.0 {
            num / den
        } else {
            self.singletons[Level::M as usize]
        }
    }

    /// [`Self::infer`] of every lane of `a`, `b`, equal to it to the last bit: every rule is visited for every
    /// lane, and a rule adds its terms to a lane's sums only where `infer` would (both degrees non-zero), in the
    /// same order, so the sums are the same IEEE operations. Vectorises over the lanes.
    #[inline(always)]
    #[allow(clippy::inline_always)] // inlined into the lane experts' target-feature copies
    pub fn infer_lanes<const N: usize>(&self, a: &[f64; N], b: &[f64; N]) -> [f64; N] {
        let mut mu_b = [[0.0; N]; MAX_SETS];
        for (j, set_b) in self.sets_b.iter().enumerate() {
            mu_b[j] = set_b.degree_lanes(b);
        }
        let mut num = [0.0; N];
        let mut den = [0.0; N];
        for (i, set_a) in self.sets_a.iter().enumerate() {
            let mu_a = set_a.degree_lanes(a);
            for (j, mu_b) in mu_b[..self.sets_b.len()].iter().enumerate() {
                let out = self.singletons[self.rules[i][j] as usize];
                let w: [f64; N] = match self.and {
                    AndOperator::Product => std::array::from_fn(|l| mu_a[l] * mu_b[l]),
                    AndOperator::Min => std::array::from_fn(|l| mu_a[l].min(mu_b[l])),
                };
                for l in 0..N {
                    // `&`, not `&&`: a mask, not a branch.
                    #[allow(clippy::needless_bitwise_bool)]
                    let fired = (mu_a[l] != 0.0) & (mu_b[l] != 0.0);
                    let (n, d) = (num[l] + w[l] * out, den[l] + w[l]);
                    num[l] = if fired { n } else { num[l] };
                    den[l] = if fired { d } else { den[l] };
                }
            }
        }
        let middle = self.singletons[Level::M as usize];
        std::array::from_fn(|l| {
            if den[l] > 0.0 {
                num[l] / den[l]
            } else {
                middle
            }
        })
    }

    /// The singleton outputs `[S, M, B]`.
    pub fn singletons(&self) -> [f64; 3] {
        self.singletons
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memberships_match_hand_values_including_the_edges() {
        let sets = five_sets();
        let cases: [(f64, [f64; 5]); 9] = [
            (-2.0, [1.0, 0.0, 0.0, 0.0, 0.0]),
            (-1.0, [1.0, 0.0, 0.0, 0.0, 0.0]),
            (-0.75, [0.5, 0.5, 0.0, 0.0, 0.0]),
            (-0.5, [0.0, 1.0, 0.0, 0.0, 0.0]),
            (-0.1, [0.0, 0.2, 0.8, 0.0, 0.0]),
            (0.0, [0.0, 0.0, 1.0, 0.0, 0.0]),
            (0.3, [0.0, 0.0, 0.4, 0.6, 0.0]),
            (1.0, [0.0, 0.0, 0.0, 0.0, 1.0]),
            (5.0, [0.0, 0.0, 0.0, 0.0, 1.0]),
        ];
        for (x, expected) in cases {
            for (k, m) in sets.iter().enumerate() {
                assert!(
                    (m.degree(x) - expected[k]).abs() < 1e-12,
                    "x = {x}, set {k}: {}",
                    m.degree(x)
                );
            }
            let total: f64 = sets.iter().map(|m| m.degree(x)).sum();
            assert!((total - 1.0).abs() < 1e-12, "partition of unity at {x}");
        }
        let trap = Membership::Trapezoid {
            a: 0.0,
            b: 1.0,
            c: 2.0,
            d: 4.0,
        };
        assert_eq!(
            [
                trap.degree(-1.0),
                trap.degree(0.5),
                trap.degree(1.5),
                trap.degree(3.0),
                trap.degree(9.0)
            ],
            [0.0, 0.5, 1.0, 0.5, 0.0]
        );
    }

    #[test]
    fn inference_matches_hand_computed_values() {
        let flc = SugenoSystem::paper(paper_rule_table(), [49.0, 50.0, 51.0], AndOperator::Product)
            .unwrap();
        // a = s = 0.25: ZE 0.5, PM 0.5. b = e = 0.25: ZE 0.5, PM 0.5.
        // Rules: (ZE,ZE)=M, (ZE,PM)=B, (PM,ZE)=B, (PM,PM)=B, all weights 0.25 → (50 + 3·51)/4 = 50.75.
        assert!((flc.infer(0.25, 0.25) - 50.75).abs() < 1e-12);
        // a = −0.75 (NB 0.5, NM 0.5), b = 0.5 (PM 1): rows NB, NM at column PM are S → 49.
        assert!((flc.infer(-0.75, 0.5) - 49.0).abs() < 1e-12);
        // Min AND: a = 0.1 (ZE 0.8, PM 0.2), b = 0 (ZE 1): (ZE,ZE)=M w 0.8, (PM,ZE)=B w 0.2 → 50.2.
        let min =
            SugenoSystem::paper(paper_rule_table(), [49.0, 50.0, 51.0], AndOperator::Min).unwrap();
        assert!((min.infer(0.1, 0.0) - 50.2).abs() < 1e-12);
        // Product: same weights here (one input is crisp) → also 50.2.
        assert!((flc.infer(0.1, 0.0) - 50.2).abs() < 1e-12);
        // Beyond the universe the shoulders saturate.
        assert_eq!(flc.infer(-7.0, -7.0), 51.0);
        assert_eq!(flc.infer(7.0, -7.0), 49.0);
    }

    #[test]
    fn malformed_systems_are_rejected() {
        let mut bad = paper_rule_table();
        bad.pop();
        assert!(SugenoSystem::paper(bad, [1.0, 2.0, 3.0], AndOperator::Product).is_err());
        let sets = vec![Membership::Triangle {
            left: 0.0,
            peak: 0.0,
            right: 1.0,
        }];
        assert!(
            SugenoSystem::new(
                sets.clone(),
                sets,
                vec![vec![Level::M]],
                [1.0, 2.0, 3.0],
                AndOperator::Min
            )
            .is_err()
        );
        assert!(
            SugenoSystem::paper(paper_rule_table(), [1.0, f64::NAN, 3.0], AndOperator::Min)
                .is_err()
        );
    }
}

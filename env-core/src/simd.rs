//! The one home of the vector extensions: [`SimdLevel`] (detected once per process) and `dispatch!`, the one
//! way a kernel is run at a level. Every kernel family (the physics-only batch, the env's lane blocks, the
//! reference sampler) writes its body once as an `#[inline(always)]` function, adds `#[target_feature]` copies
//! that call it, and picks the copy with `dispatch!`; the copies run the same IEEE operations in the same order
//! (Rust never contracts `a * b + c` into an FMA), so every level gives the same bits as the scalar path.

use std::sync::OnceLock;

/// A vector extension the batch's block step can be compiled for, narrowest first (so `Ord` compares width).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum SimdLevel {
    /// Plain x86-64 (SSE2) or any other target.
    Baseline,
    /// AVX2.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// AVX-512F.
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl SimdLevel {
    /// The widest level this CPU offers (detected on the first call, then remembered).
    pub fn detect() -> Self {
        static DETECTED: OnceLock<SimdLevel> = OnceLock::new();
        *DETECTED.get_or_init(|| {
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx512f") {
                    return Self::Avx512;
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    return Self::Avx2;
                }
            }
            Self::Baseline
        })
    }

    /// Every level this CPU can run, narrowest first.
    pub fn available() -> Vec<Self> {
        let widest = Self::detect();
        let all = [
            Self::Baseline,
            #[cfg(target_arch = "x86_64")]
            Self::Avx2,
            #[cfg(target_arch = "x86_64")]
            Self::Avx512,
        ];
        all.into_iter().filter(|l| *l <= widest).collect()
    }
}

/// Runs the copy of a kernel compiled for `level` (a [`SimdLevel`]):
/// `dispatch!(level, baseline_call, avx2: avx2_call, avx512: avx512_call)`; the `avx2`/`avx512` calls are to
/// `#[target_feature]` functions. A level above `Baseline` exists only where [`SimdLevel::detect`] found its
/// feature (a configured maximum can only narrow it), which is what makes the calls sound.
macro_rules! dispatch {
    ($level:expr, $baseline:expr, avx2: $avx2:expr, avx512: $avx512:expr $(,)?) => {
        match $level {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: Avx512 is only ever chosen after `is_x86_feature_detected!("avx512f")` (`SimdLevel::detect`).
            $crate::simd::SimdLevel::Avx512 => unsafe { $avx512 },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: Avx2 is only ever chosen after `is_x86_feature_detected!("avx2")` (`SimdLevel::detect`).
            $crate::simd::SimdLevel::Avx2 => unsafe { $avx2 },
            $crate::simd::SimdLevel::Baseline => $baseline,
        }
    };
}
pub(crate) use dispatch;

//! Shared helpers for the baselines tests (not a test on its own).
#![allow(dead_code, clippy::unwrap_used)]

use quadgym_baselines::ControllerConfig;
use quadgym_baselines::controllers::CONTROLLER_NAMES;

/// Every expert with its default config at the paper's ±2 % spread.
pub fn all_experts() -> Vec<ControllerConfig> {
    CONTROLLER_NAMES
        .iter()
        .map(|n| ControllerConfig::by_name(n, 0.02).unwrap())
        .collect()
}

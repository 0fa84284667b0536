//! Verification scenarios of this system (see `mod.rs` for the contract).

use super::Scenario;

pub fn scenarios() -> Vec<Scenario> {
    Vec::new()
}

//! # vsim
//!
//! Facade over the vsim crates, re-exported under short names. Pick a single crate
//! (`vsim-octree`, `vsim-rigid`, …) when you need only one system.
#![forbid(unsafe_code)]

pub use vsim_math as math;
pub use vsim_octree as octree;
pub use vsim_rigid as rigid;
pub use vsim_sim_runner as runner;
pub use vsim_spook_solver as spook;
pub use vsim_springs as springs;

//! Ropes: N particles joined by distance constraints `g_k = |x_k - x_{k+1}| - l_k`, built on the
//! SPOOK solver (docs/physics.md#spook). A rope is a chain: its constraint graph is detected as
//! [`crate::GraphShape::Chain`] and [`crate::SolverKind::Auto`] solves it directly in O(n).
//!
//! Build a [`RopeDesc`], call [`RopeDesc::build`], then [`Rope::step`].

mod attach;
mod desc;
mod implicit;
mod state;
mod step;

pub use attach::{AttachedBody, RopeEnd};
pub use desc::{RopeDesc, RopeMethod};
pub use state::RopeState;
pub use step::{Rope, StepStats};

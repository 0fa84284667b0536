//! Scenes written once for the tests, the criterion benches and `cargo xtask verify`: the
//! particle system's ([`particles`]: pits, a converging cloud, an oblique impact) and the
//! rigid spheres' ([`rigid`]: stacks, a column, pits, a gas, pyramids, a heavy sphere on a
//! pile) and the ropes' ([`rope`]: the report's rope, a heavy end, a slack chain, a chain
//! between two balls, the discrete catenary); [`relax`]: the SPOOK softness study of a rope
//! link and a contact.

pub mod particles;
pub mod relax;
pub mod rigid;
pub mod rope;

//! The tunable parameters the viewer offers: the world's own list ([`World::params`]), so a new
//! parameter of any system appears in the page as one more slider.
//!
//! Today: `dt` (from `dt₀ / 20` to `4 dt₀`, logarithmic), and with a cloth its stiffness factor
//! and integrator (a choice: explicit, symplectic, implicit Euler), with ropes the Gauss–Seidel
//! iteration cap (an integer), with rigid spheres the sweeps (an integer) and the solver (a
//! choice: auto, pgs, pgs+direct_chains, direct). Ranges are fixed when a scene is loaded.

use super::protocol::ParamInfo;
use vsim_sim_runner::{Scene, World};

/// The parameters of `world` with their ranges and current values.
#[must_use]
pub fn describe(_scene: &Scene, world: &World) -> Vec<ParamInfo> {
    world
        .params()
        .into_iter()
        .map(|p| ParamInfo {
            name: p.name.into(),
            value: p.value,
            min: p.min,
            max: p.max,
            log: p.log,
            integer: p.integer,
            choices: p.choices.iter().map(|&c| c.to_string()).collect(),
        })
        .collect()
}

/// Current values of the parameters `describe` lists, in its order (read back from the world,
/// so the page shows what the simulation really uses).
pub fn values(world: &World, out: &mut Vec<f64>) {
    out.clear();
    out.extend(world.params().into_iter().map(|p| p.value));
}

/// Sets parameter `index` to `value`.
///
/// # Errors
/// A message when the index is unknown, the value is outside the parameter's range, or the
/// world refuses it.
pub fn set(world: &mut World, params: &[ParamInfo], index: u16, value: f64) -> Result<(), String> {
    let p = params
        .get(usize::from(index))
        .ok_or_else(|| format!("no parameter {index} (there are {})", params.len()))?;
    if super::protocol::in_range(p, value).is_none() {
        return Err(format!(
            "{} = {value} is outside [{}, {}]",
            p.name, p.min, p.max
        ));
    }
    world.set_param(&p.name, value).map_err(|e| e.to_string())
}

//! Cloth and rope particles in contact with the rigid spheres, two-way
//! (docs/physics.md#particle-sphere-contact).
//!
//! # The split
//!
//! The systems whose particles collide step first (the cloth with its integrator, the ropes
//! not attached to a sphere with their links); then one contact solve joins them with the
//! spheres, before the rigid step:
//!
//! 1. [`SphereContacts::begin`], at the start of the step: the colliding particles' positions
//!    `x0` and velocities `v0` are kept.
//! 2. [`SphereContacts::solve`], after the particles' steps: every particle `p` (radius `r_p`)
//!    near a sphere `s` (centre `c`, radius `R`) at the start of the step,
//!    `gap = |x0_p - c0| - R - r_p` closer than the two could approach within the step
//!    (`h (|v_s| + |v_p|)`), gets one contact: normal `n = (x0_p - c0) / |x0_p - c0|` from the
//!    sphere to the particle, the SPOOK normal row `G v + Sigma lambda = q` with
//!    `q = -a gap + b n.(v0_p - v0_s)` (touching) or `-gap / h` (speculative), `lambda >= 0`,
//!    and the Coulomb friction disc `|lambda_t| <= mu lambda`, the rigid system's `compliance`
//!    and `relaxation`. The bodies enter with the velocities of their step: the particles that
//!    stepped with what their step ended with, the spheres (and the particles of ropes
//!    attached to a sphere, which step after the spheres) with `v0 + h g`; the particles have
//!    inverse mass `1/m` (0 when pinned) and no rotation. `vsim_spook_solver::ContactSolver`
//!    solves the rows by projected Gauss–Seidel (the rigid system's `iterations` sweeps).
//! 3. Each body's velocity change `dv` goes back to its system: a particle that has stepped
//!    gets `v += dv`, `x += h dv` (as if it had been in its step); a sphere (and an attached
//!    rope's particle) gets `v += dv` (and `w += dw`) before its own step, which integrates it
//!    together with its contacts (`RigidSpheres::apply_joint_change` with `h = 0`, which books
//!    the work in the rigid energy check). A push on a sphere so reaches the spheres under it
//!    within the same step.
//!
//! The sphere's lever is the distance to the particle's centre, `|x0_p - c0|` (the particle
//! has no rotation, so the pair's friction impulse acts on the sphere at the particle's
//! centre): every impulse pair then has no moment about any point at the step's start, and
//! with each step's `x = x0 + h v` the world's linear and angular momentum are conserved to
//! rounding.
//!
//! 4. [`SphereContacts::settle`], after every system's step: the same rows solved again over
//!    the velocities the steps ended with, the changes applied as after a step: a particle on
//!    a sphere that its pile held still is stopped at its row's target in this step (without
//!    it, it sinks by about `h^2 g / a` a step before its row pushes it back).
//!
//! No warm start (nothing carries across steps but the solver's floored islands, which the
//! snapshot keeps); every buffer is kept between steps.

use vsim_math::{Real, Sphere, Vec3};
use vsim_octree::{Octree, OctreeConfig};
use vsim_rigid::{ParticleSystem, RigidConfig, RigidError, RigidSpheres};
use vsim_spook_solver::{
    ContactBodies, ContactMethod, ContactRow, ContactRows, ContactSettings, ContactSolver,
    SolverMemory, SpookParams, contact_rhs,
};
use vsim_springs::SpringSystem;

use super::surface::{self, INTERIOR, SurfaceRow, closest_on_segment, closest_on_triangle};
use crate::scene::{CollidingParticles, Collision, SphereSet};
use vsim_spook_solver::Rope;

/// The SPOOK coefficients of the contact rows for a step of length `h`: the rigid system's
/// `compliance` and `relaxation` over one substep of `h` (docs/physics.md#spook-parameters).
///
/// # Errors
/// The parameter that is out of range, by name (a step length that is not finite and `> 0`,
/// a negative compliance or relaxation), as the message.
pub(crate) fn spook_params(h: Real, cfg: &RigidConfig) -> Result<SpookParams, String> {
    SpookParams::substep(h, 1, cfg.compliance, cfg.relaxation)
        .map_err(|e| format!("contact rows' SPOOK parameters: {e}"))
}

/// The particle–sphere contact pass of a world with `[[collide]]` entries.
#[derive(Debug)]
pub(crate) struct SphereContacts {
    entries: Vec<Collision>,
    /// Whether each entry's particles step after the spheres (a rope, when one hangs on a
    /// sphere).
    late: Vec<bool>,
    /// Whether the ropes step after the spheres.
    ropes_late: bool,
    /// Whether an entry collides with the rigid spheres, with the particle-system spheres.
    uses: [bool; 2],
    /// The solver's sphere bodies: the rigid spheres (`0..nr`, when an entry uses them), then
    /// the particle-system spheres (`nr..ns`).
    nr: usize,
    ns: usize,
    /// The spheres at the start of the step, and their radii.
    sx0: Vec<Vec3>,
    sv0: Vec<Vec3>,
    sr: Vec<Real>,
    /// Each entry's particles at the start of the step (positions, velocities).
    px0: Vec<Vec<Vec3>>,
    pv0: Vec<Vec<Vec3>>,
    /// The spheres' broad phase: each sphere grown by its reach.
    grown: Vec<Sphere>,
    tree: Octree,
    found: Vec<u32>,
    /// Solver bodies: the spheres, then one per particle in contact.
    v: Vec<Vec3>,
    v_in: Vec<Vec3>,
    w: Vec<Real>,
    omega: Vec<Vec3>,
    omega_in: Vec<Vec3>,
    inv_inertia: Vec<Real>,
    /// `(entry, particle)` of each particle body.
    owner: Vec<(u32, u32)>,
    /// Solver body of each particle of the entry being gathered (`u32::MAX`: none yet).
    body_of: Vec<u32>,
    rows: ContactRows,
    solver: ContactSolver,
    /// Each entry's surface features (`surface = true`): the cloth's triangles and its unique
    /// edges (`[a, b, u32::MAX]`), or the rope's links; built at the first solve.
    features: Vec<Vec<[u32; 3]>>,
    /// The sphere–triangle and sphere–link rows of the step (`surface.rs`).
    surface: Vec<SurfaceRow>,
    /// Contacts of the last step.
    pub(crate) contacts: usize,
    /// Whether the buffers got their room (at the first solve).
    reserved: bool,
}

/// The particles of one entry as the pass reads them.
struct Particles<'a> {
    x: &'a [Vec3],
    v: &'a [Vec3],
    /// `1/m`, 0 when pinned.
    inv_mass: &'a dyn Fn(usize) -> Real,
}

fn cloth_inv_mass(c: &SpringSystem) -> impl Fn(usize) -> Real + '_ {
    move |i| {
        if c.is_pinned(i) == Some(true) {
            0.0
        } else {
            1.0 / c.masses()[i]
        }
    }
}

/// Whether the sphere's side of each impulse is applied (always, but for the mutant
/// `couple_sphere_side_dropped`).
#[inline]
fn sphere_side() -> bool {
    #[cfg(feature = "mutation")]
    if vsim_math::mutation::is("couple_sphere_side_dropped") {
        return false;
    }
    true
}

/// Whether the particle-system sphere's side of each impulse is applied (always, but for the
/// mutant `couple_particle_sphere_side_dropped`).
#[inline]
fn particle_sphere_side() -> bool {
    #[cfg(feature = "mutation")]
    if vsim_math::mutation::is("couple_particle_sphere_side_dropped") {
        return false;
    }
    true
}

/// The solver-body lists a gather adds particle bodies to.
struct BodyLists<'a> {
    body_of: &'a mut [u32],
    owner: &'a mut Vec<(u32, u32)>,
    v: &'a mut Vec<Vec3>,
    w: &'a mut Vec<Real>,
    omega: &'a mut Vec<Vec3>,
    inv_inertia: &'a mut Vec<Real>,
}

impl BodyLists<'_> {
    /// The solver body of particle `i` of entry `k`, added (velocity `v`, inverse mass `w`)
    /// if it has none yet.
    fn body(&mut self, k: usize, i: usize, v: Vec3, w: Real, rotation: bool) -> u32 {
        if self.body_of[i] == u32::MAX {
            self.body_of[i] = self.v.len() as u32;
            self.owner.push((k as u32, i as u32));
            self.v.push(v);
            self.w.push(w);
            if rotation {
                self.omega.push(Vec3::ZERO);
                self.inv_inertia.push(0.0);
            }
        }
        self.body_of[i]
    }
}

/// The sphere systems a pass reads and changes (either may be absent).
pub(crate) struct SphereSystems<'a> {
    pub(crate) rigid: Option<&'a mut RigidSpheres>,
    pub(crate) particles: Option<&'a mut ParticleSystem>,
}

impl SphereSystems<'_> {
    /// The contact parameters: the rigid system's configuration, or (particle-system spheres
    /// only) the rigid defaults with the particle system's gravity.
    pub(crate) fn config(&self) -> RigidConfig {
        match (&self.rigid, &self.particles) {
            (Some(rb), _) => *rb.config(),
            (None, Some(p)) => RigidConfig {
                gravity: p.config().gravity,
                ..RigidConfig::default()
            },
            (None, None) => RigidConfig::default(),
        }
    }
}

impl SphereContacts {
    /// The pass for `entries` (non-empty); with `ropes_late` (a rope hangs on a sphere) the
    /// ropes step after the spheres.
    pub(crate) fn new(entries: Vec<Collision>, ropes_late: bool) -> Self {
        let n = entries.len();
        let late = entries
            .iter()
            .map(|e| ropes_late && matches!(e.particles, CollidingParticles::Rope(_)))
            .collect();
        Self {
            uses: [SphereSet::Rigid, SphereSet::Particles]
                .map(|set| entries.iter().any(|e| e.spheres == set)),
            entries,
            late,
            ropes_late,
            nr: 0,
            ns: 0,
            sx0: Vec::new(),
            sv0: Vec::new(),
            sr: Vec::new(),
            px0: vec![Vec::new(); n],
            pv0: vec![Vec::new(); n],
            grown: Vec::new(),
            tree: Octree::new(OctreeConfig::default()),
            found: Vec::new(),
            v: Vec::new(),
            v_in: Vec::new(),
            w: Vec::new(),
            omega: Vec::new(),
            omega_in: Vec::new(),
            inv_inertia: Vec::new(),
            owner: Vec::new(),
            body_of: Vec::new(),
            rows: ContactRows::default(),
            solver: ContactSolver::new(),
            features: vec![Vec::new(); n],
            surface: Vec::new(),
            contacts: 0,
            reserved: false,
        }
    }

    /// Reserves every buffer a pass needs for the world's systems, once, when the world is
    /// built (so no step allocates them): a body for every sphere and particle, four contact
    /// rows per particle (a cloth draping over a pile, a rope on several spheres), the
    /// spheres' broad phase, the contact solver for those rows and bodies, the surface
    /// features (`surface = true`: the cloth's triangles and unique edges, a rope's links)
    /// and about one surface row per particle. Four rows per particle is a stated bound: a
    /// pass with more contacts grows the rows inside its step.
    pub(crate) fn reserve(
        &mut self,
        spheres: &SphereSystems<'_>,
        cloth: Option<&SpringSystem>,
        ropes: &[Rope],
    ) {
        if self.reserved {
            return;
        }
        let rigid = spheres.rigid.as_deref().filter(|_| self.uses[0]);
        let parts_sys = spheres.particles.as_deref().filter(|_| self.uses[1]);
        let rotation = rigid.is_some_and(|rb| rb.config().rotation);
        let ns = rigid.map_or(0, RigidSpheres::len) + parts_sys.map_or(0, ParticleSystem::len);
        let mut np = 0;
        for (k, e) in self.entries.iter().enumerate() {
            let len = match e.particles {
                CollidingParticles::Cloth => cloth.map_or(0, |c| c.positions().len()),
                CollidingParticles::Rope(r) => ropes.get(r).map_or(0, |r| r.positions().len()),
            };
            self.px0[k].reserve(len);
            self.pv0[k].reserve(len);
            np += len;
        }
        let nb = ns + np;
        for v in [
            &mut self.v,
            &mut self.v_in,
            &mut self.omega,
            &mut self.omega_in,
            &mut self.sx0,
            &mut self.sv0,
        ] {
            v.reserve(nb);
        }
        self.w.reserve(nb);
        self.sr.reserve(ns);
        self.grown.reserve(ns);
        self.tree.reserve(ns);
        self.inv_inertia.reserve(nb);
        self.owner.reserve(np);
        self.body_of.reserve(np);
        self.found.reserve(ns.max(64));
        self.rows = ContactRows::with_capacity(4 * np);
        self.solver
            .reserve(4 * np, nb, ContactMethod::Pgs, rotation);
        for (k, e) in self.entries.iter().enumerate() {
            if !e.surface {
                continue;
            }
            let f = &mut self.features[k];
            match e.particles {
                CollidingParticles::Cloth => {
                    if let Some(c) = cloth {
                        f.extend_from_slice(c.triangles());
                        let mut edges: Vec<[u32; 3]> = c
                            .triangles()
                            .iter()
                            .flat_map(|t| {
                                [[t[0], t[1]], [t[1], t[2]], [t[2], t[0]]]
                                    .map(|[a, b]| [a.min(b), a.max(b), u32::MAX])
                            })
                            .collect();
                        edges.sort_unstable();
                        edges.dedup();
                        f.extend_from_slice(&edges);
                    }
                }
                CollidingParticles::Rope(r) => {
                    if let Some(r) = ropes.get(r) {
                        let n = r.positions().len() as u32;
                        f.extend((1..n).map(|i| [i - 1, i, u32::MAX]));
                    }
                }
            }
        }
        if self.features.iter().any(|f| !f.is_empty()) {
            self.surface.reserve(np);
        }
        self.reserved = true;
    }

    /// Whether the ropes step after the spheres (a rope hangs on one).
    pub(crate) fn late_ropes(&self) -> bool {
        self.ropes_late
    }

    /// What the next pass inherits from the previous ones (the contact solver's floored
    /// islands), for a snapshot.
    pub(crate) fn memory(&self) -> SolverMemory {
        self.solver.memory()
    }

    /// Sets what the next pass inherits (from [`SphereContacts::memory`]).
    pub(crate) fn restore_memory(&mut self, m: &SolverMemory) {
        self.solver.restore_memory(m);
    }

    /// Keeps the start-of-step state of every colliding particle.
    pub(crate) fn begin(&mut self, cloth: Option<&SpringSystem>, ropes: &[Rope]) {
        for (k, e) in self.entries.iter().enumerate() {
            let (x, v) = match e.particles {
                CollidingParticles::Cloth => match cloth {
                    Some(c) => (c.positions(), c.velocities()),
                    None => (&[][..], &[][..]),
                },
                CollidingParticles::Rope(r) => match ropes.get(r) {
                    Some(r) => (r.positions(), r.velocities()),
                    None => (&[][..], &[][..]),
                },
            };
            self.px0[k].clear();
            self.px0[k].extend_from_slice(x);
            self.pv0[k].clear();
            self.pv0[k].extend_from_slice(v);
        }
    }

    /// The contact solve of a step of length `h` after the particles' steps and before the
    /// spheres' (module docs), its changes applied to both sides.
    ///
    /// # Errors
    /// The first system's refusal of a change (a non-finite velocity change: the step
    /// diverged), as `(subsystem, reason)`.
    pub(crate) fn solve(
        &mut self,
        h: Real,
        spheres: &mut SphereSystems<'_>,
        cloth: Option<&mut SpringSystem>,
        ropes: &mut [Rope],
    ) -> Result<(), (&'static str, String)> {
        let cfg = spheres.config();
        let rigid = spheres.rigid.as_deref().filter(|_| self.uses[0]);
        let parts_sys = spheres.particles.as_deref().filter(|_| self.uses[1]);
        let nr = rigid.map_or(0, RigidSpheres::len);
        let ns = nr + parts_sys.map_or(0, ParticleSystem::len);
        self.nr = nr;
        self.ns = ns;
        let rotation = rigid.is_some_and(|rb| rb.config().rotation);
        let p = spook_params(h, &cfg).map_err(|e| ("collide", e))?;
        let g = cfg.gravity;
        // The spheres have not stepped: their start state, then `v0 + h g` for the solve.
        self.sx0.clear();
        self.sv0.clear();
        self.sr.clear();
        self.w.clear();
        self.omega.clear();
        self.inv_inertia.clear();
        if let Some(rb) = rigid {
            self.sx0.extend_from_slice(rb.positions());
            self.sv0.extend_from_slice(rb.velocities());
            self.sr.extend_from_slice(rb.radii());
            self.w.extend(rb.masses().iter().map(|m| 1.0 / m));
            if rotation {
                self.omega.extend_from_slice(rb.angular_velocities());
                for i in 0..nr {
                    self.inv_inertia.push(
                        rb.inverse_inertia(i)
                            .map_err(|e| ("rigid", e.to_string()))?,
                    );
                }
            }
        }
        if let Some(ps) = parts_sys {
            self.sx0.extend_from_slice(ps.positions());
            self.sv0.extend_from_slice(ps.velocities());
            self.sr.extend_from_slice(ps.radii());
            self.w.extend(ps.masses().iter().map(|m| 1.0 / m));
            if rotation {
                self.omega.extend((nr..ns).map(|_| Vec3::ZERO));
                self.inv_inertia.extend((nr..ns).map(|_| 0.0));
            }
        }
        // Solver bodies: the spheres first.
        self.v.clear();
        self.v.extend(self.sv0.iter().map(|&v| v + h * g));
        // Each sphere grown by the distance it can cover within the step.
        self.grown.clear();
        for i in 0..ns {
            let speed = self.sv0[i].length().max(self.v[i].length());
            self.grown
                .push(Sphere::new(self.sx0[i], self.sr[i] + h * speed));
        }
        self.tree.build(&self.grown);
        self.rows.clear();
        self.surface.clear();
        self.owner.clear();
        for (k, e) in self.entries.iter().enumerate() {
            let late = self.late[k];
            let range = match e.spheres {
                SphereSet::Rigid => 0..nr,
                SphereSet::Particles => nr..ns,
            };
            let cloth_ref = cloth.as_deref();
            let inv_c;
            let inv_r;
            let parts = match e.particles {
                CollidingParticles::Cloth => {
                    let Some(c) = cloth_ref else { continue };
                    inv_c = cloth_inv_mass(c);
                    Particles {
                        x: &self.px0[k],
                        v: c.velocities(),
                        inv_mass: &inv_c,
                    }
                }
                CollidingParticles::Rope(r) => {
                    let Some(r) = ropes.get(r) else { continue };
                    let w = r.inverse_masses();
                    inv_r = move |i: usize| w[i];
                    Particles {
                        x: &self.px0[k],
                        v: r.velocities(),
                        inv_mass: &inv_r,
                    }
                }
            };
            self.body_of.clear();
            self.body_of.resize(parts.x.len(), u32::MAX);
            for (i, &x0) in parts.x.iter().enumerate() {
                let v0 = self.pv0[k][i];
                let vp = if late { v0 + h * g } else { parts.v[i] };
                let reach = h * v0.length().max(vp.length());
                let q = Sphere::new(x0, e.radius + reach);
                self.tree.query_sphere(&q, &mut self.found);
                // The octree's order is deterministic; sorted, a contact's row order does not
                // depend on the tree's shape.
                self.found.sort_unstable();
                for &s in &self.found {
                    let s = s as usize;
                    if !range.contains(&s) {
                        continue;
                    }
                    let d = x0 - self.sx0[s];
                    let dist = d.length();
                    if dist.is_nan() || dist <= 0.0 {
                        continue; // a particle at the centre has no normal
                    }
                    let n = d / dist;
                    let gap = dist - self.sr[s] - e.radius;
                    let approach = self.grown[s].radius - self.sr[s] + reach;
                    if gap > approach {
                        continue;
                    }
                    let mut lists = BodyLists {
                        body_of: &mut self.body_of,
                        owner: &mut self.owner,
                        v: &mut self.v,
                        w: &mut self.w,
                        omega: &mut self.omega,
                        inv_inertia: &mut self.inv_inertia,
                    };
                    lists.body(k, i, vp, (parts.inv_mass)(i), rotation);
                    let vn0 = n.dot(v0 - self.sv0[s]);
                    self.rows.push(&ContactRow {
                        a: s as u32,
                        b: self.body_of[i],
                        n,
                        ra: dist,
                        rb: 0.0,
                        q: contact_rhs(&p, h, gap, vn0),
                        sigma: p.sigma,
                        mu: e.friction,
                        bounce: (vn0 < -cfg.restitution_threshold && gap <= 0.0).then_some(0.0),
                        lambda_n: 0.0,
                        lambda_t: Vec3::ZERO,
                    });
                }
            }
            // The triangles' and links' interiors (`surface.rs`).
            for f in &self.features[k] {
                let nv = if f[2] == u32::MAX { 2 } else { 3 };
                let mut xs = [Vec3::ZERO; 3];
                let mut vps = [Vec3::ZERO; 3];
                let mut reach: Real = 0.0;
                for j in 0..nv {
                    let i = f[j] as usize;
                    let v0 = self.pv0[k][i];
                    xs[j] = parts.x[i];
                    vps[j] = if late { v0 + h * g } else { parts.v[i] };
                    reach = reach.max(h * v0.length().max(vps[j].length()));
                }
                let centre = xs[..nv].iter().copied().sum::<Vec3>() / nv as Real;
                let size = xs[..nv]
                    .iter()
                    .map(|x| x.distance(centre))
                    .fold(0.0, Real::max);
                let q = Sphere::new(centre, size + e.radius + reach);
                self.tree.query_sphere(&q, &mut self.found);
                self.found.sort_unstable();
                for &s in &self.found {
                    let s = s as usize;
                    if !range.contains(&s) {
                        continue;
                    }
                    let c = self.sx0[s];
                    let (xc, weights) = if nv == 3 {
                        closest_on_triangle(c, xs[0], xs[1], xs[2])
                    } else {
                        let (xc, t) = closest_on_segment(c, xs[0], xs[1]);
                        (xc, [1.0 - t, t, 0.0])
                    };
                    if weights[..nv].iter().any(|&w| w <= INTERIOR) {
                        continue; // a lower feature's (an edge's, a particle's) contact
                    }
                    let d = xc - c;
                    let dist = d.length();
                    if dist.is_nan() || dist <= 0.0 {
                        continue;
                    }
                    let n = d / dist;
                    let gap = dist - self.sr[s] - e.radius;
                    let approach = self.grown[s].radius - self.sr[s] + reach;
                    if gap > approach {
                        continue;
                    }
                    let mut bodies = [u32::MAX; 3];
                    let mut v0c = Vec3::ZERO;
                    let mut lists = BodyLists {
                        body_of: &mut self.body_of,
                        owner: &mut self.owner,
                        v: &mut self.v,
                        w: &mut self.w,
                        omega: &mut self.omega,
                        inv_inertia: &mut self.inv_inertia,
                    };
                    for j in 0..nv {
                        let i = f[j] as usize;
                        bodies[j] = lists.body(k, i, vps[j], (parts.inv_mass)(i), rotation);
                        v0c += weights[j] * self.pv0[k][i];
                    }
                    if nv == 2 {
                        bodies[2] = bodies[0];
                    }
                    let vn0 = n.dot(v0c - self.sv0[s]);
                    self.surface.push(SurfaceRow {
                        sphere: s as u32,
                        bodies,
                        weights,
                        n,
                        lever: dist,
                        q: contact_rhs(&p, h, gap, vn0),
                        sigma: p.sigma,
                        mu: e.friction,
                        lambda_n: 0.0,
                        lambda_t: Vec3::ZERO,
                    });
                }
            }
        }
        self.contacts = self.rows.len() + self.surface.len();
        if self.contacts == 0 {
            return Ok(());
        }
        self.solve_and_apply(h, &cfg, spheres, cloth, ropes, false)
    }

    /// The second pass, after every system's step: the rows of [`SphereContacts::solve`]
    /// solved again over the velocities the steps ended with (the spheres' contacts and the
    /// attached ropes' links included), from zero impulses, the changes applied as to bodies
    /// that have stepped (`v += dv`, `x += h dv`). A particle whose sphere its pile held still
    /// is so stopped at its row's target in this step.
    ///
    /// # Errors
    /// As [`SphereContacts::solve`].
    pub(crate) fn settle(
        &mut self,
        h: Real,
        spheres: &mut SphereSystems<'_>,
        cloth: Option<&mut SpringSystem>,
        ropes: &mut [Rope],
    ) -> Result<(), (&'static str, String)> {
        if self.rows.is_empty() && self.surface.is_empty() {
            return Ok(());
        }
        let cfg = spheres.config();
        let (nr, ns) = (self.nr, self.ns);
        let rotation = !self.omega.is_empty();
        if let Some(rb) = spheres.rigid.as_deref().filter(|_| self.uses[0]) {
            self.v[..nr].copy_from_slice(rb.velocities());
            if rotation {
                self.omega[..nr].copy_from_slice(rb.angular_velocities());
            }
        }
        if let Some(ps) = spheres.particles.as_deref().filter(|_| self.uses[1]) {
            self.v[nr..ns].copy_from_slice(ps.velocities());
        }
        for (b, &(k, i)) in self.owner.iter().enumerate() {
            let i = i as usize;
            self.v[ns + b] = match self.entries[k as usize].particles {
                CollidingParticles::Cloth => {
                    cloth.as_deref().map_or(Vec3::ZERO, |c| c.velocities()[i])
                }
                CollidingParticles::Rope(r) => {
                    ropes.get(r).map_or(Vec3::ZERO, |r| r.velocities()[i])
                }
            };
        }
        self.solve_and_apply(h, &cfg, spheres, cloth, ropes, true)
    }

    /// Solves the rows over the bodies' velocities in `v` (and `omega`) and hands each change
    /// back to its system: after its step (`stepped`, or a particle whose system has stepped)
    /// `v += dv`, `x += h dv`; before it `v += dv`.
    fn solve_and_apply(
        &mut self,
        h: Real,
        cfg: &RigidConfig,
        spheres: &mut SphereSystems<'_>,
        mut cloth: Option<&mut SpringSystem>,
        ropes: &mut [Rope],
        stepped: bool,
    ) -> Result<(), (&'static str, String)> {
        let (nr, ns) = (self.nr, self.ns);
        let rotation = !self.omega.is_empty();
        self.v_in.clear();
        self.v_in.extend_from_slice(&self.v);
        self.omega_in.clear();
        self.omega_in.extend_from_slice(&self.omega);
        let settings = ContactSettings {
            method: ContactMethod::Pgs,
            iterations: cfg.iterations,
            warm_start: false,
            restitution_iterations: cfg.restitution_iterations,
            ..ContactSettings::default()
        };
        let mut bodies = ContactBodies {
            v: &mut self.v,
            inv_mass: &self.w,
            omega: &mut self.omega,
            inv_inertia: &self.inv_inertia,
        };
        if !self.rows.is_empty() {
            self.solver.solve(&mut self.rows, &mut bodies, &settings);
        }
        if !self.surface.is_empty() {
            // Each pass from zero impulses, after the particle rows, over the same bodies.
            for r in &mut self.surface {
                r.lambda_n = 0.0;
                r.lambda_t = Vec3::ZERO;
            }
            let mut b = surface::Bodies {
                v: &mut self.v,
                inv_mass: &self.w,
                omega: &mut self.omega,
                inv_inertia: &self.inv_inertia,
            };
            surface::solve(&mut self.surface, &mut b, cfg.iterations);
        }
        // Back to the systems, spheres in index order, then particles in body order.
        let hs = if stepped { h } else { 0.0 };
        if let Some(rb) = spheres.rigid.as_deref_mut().filter(|_| self.uses[0])
            && sphere_side()
        {
            for i in 0..nr {
                let dv = self.v[i] - self.v_in[i];
                let dw = if rotation {
                    self.omega[i] - self.omega_in[i]
                } else {
                    Vec3::ZERO
                };
                if dv != Vec3::ZERO || dw != Vec3::ZERO {
                    rb.apply_joint_change(i, dv, dw, hs)
                        .map_err(|e: RigidError| ("rigid", e.to_string()))?;
                }
            }
        }
        if let Some(ps) = spheres.particles.as_deref_mut().filter(|_| self.uses[1])
            && particle_sphere_side()
        {
            for i in nr..ns {
                let dv = self.v[i] - self.v_in[i];
                if dv != Vec3::ZERO {
                    crate::world::particle_joint_change(ps, i - nr, dv, hs)
                        .map_err(|e: RigidError| ("particles", e.to_string()))?;
                }
            }
        }
        for (b, &(k, i)) in self.owner.iter().enumerate() {
            let b = ns + b;
            let dv = self.v[b] - self.v_in[b];
            if dv == Vec3::ZERO || self.w[b] == 0.0 {
                continue;
            }
            let i = i as usize;
            match self.entries[k as usize].particles {
                CollidingParticles::Cloth => {
                    if let Some(c) = cloth.as_deref_mut() {
                        c.apply_velocity_change(i, dv, h)
                            .map_err(|e| ("cloth", e.to_string()))?;
                    }
                }
                CollidingParticles::Rope(r) => {
                    if let Some(r) = ropes.get_mut(r) {
                        let done = if self.late[k as usize] && !stepped {
                            let v = r.velocities()[i] + dv;
                            r.set_velocity(i, v)
                        } else {
                            r.apply_velocity_change(i, dv, h)
                        };
                        done.map_err(|e| ("rope", e.to_string()))?;
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::spook_params;
    use vsim_rigid::RigidConfig;
    use vsim_spook_solver::Relaxation;

    /// An invalid SPOOK parameter is an error naming it (formerly a silent fallback to zero
    /// stabilisation); valid ones give the rigid system's own coefficients.
    #[test]
    fn invalid_spook_parameters_are_named() {
        let cfg = RigidConfig::default();
        let p = spook_params(0.01, &cfg).unwrap();
        assert_eq!(
            p,
            vsim_spook_solver::SpookParams::substep(0.01, 1, cfg.compliance, cfg.relaxation)
                .unwrap()
        );
        assert!(p.a > 0.0 && p.b > 0.0);
        let e = spook_params(0.0, &cfg).unwrap_err();
        assert!(e.contains("time step h"), "{e}");
        let bad = RigidConfig {
            relaxation: Relaxation::Time(-1.0),
            ..cfg
        };
        let e = spook_params(0.01, &bad).unwrap_err();
        assert!(e.contains("relaxation"), "{e}");
        let bad = RigidConfig {
            compliance: Real::NAN,
            ..cfg
        };
        let e = spook_params(0.01, &bad).unwrap_err();
        assert!(e.contains("compliance"), "{e}");
    }

    use vsim_math::Real;
}

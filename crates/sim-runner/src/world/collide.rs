//! The step of a world with `[[collide]]` (docs/physics.md#particle-sphere-contact): the
//! systems whose particles collide step first, then the particle–sphere contacts are solved,
//! then the sphere systems step (the particle system's spheres, then the rigid spheres; after
//! them the ropes, when one hangs on a sphere), then the contacts' second pass.

use super::ropes::Ropes;
use super::spheres::{Particles, Rigid};
use super::springs::{Kind, Springs};
use super::system::{Failure, System};
use super::{StepReport, World};
use crate::couple::contacts::SphereSystems;
use std::any::Any;
use vsim_rigid::{ParticleSystem, RigidSpheres};
use vsim_spook_solver::Rope;
use vsim_springs::SpringSystem;

/// The sphere systems, the cloth and the ropes of `systems`, each mutably.
fn parts(
    systems: &mut [Box<dyn System>],
) -> (SphereSystems<'_>, Option<&mut SpringSystem>, &mut [Rope]) {
    let (mut rigid, mut particles, mut cloth, mut ropes) = (None, None, None, &mut [][..]);
    for s in systems.iter_mut() {
        let s = &mut **s as &mut dyn Any;
        if s.is::<Rigid>() {
            rigid = s
                .downcast_mut::<Rigid>()
                .map(|r| &mut r.sys as &mut RigidSpheres);
        } else if s.is::<Particles>() {
            particles = s
                .downcast_mut::<Particles>()
                .map(|p| &mut p.0 as &mut ParticleSystem);
        } else if s.is::<Springs>() {
            if let Some(c) = s.downcast_mut::<Springs>()
                && c.kind == Kind::Cloth
            {
                cloth = Some(&mut c.sys);
            }
        } else if let Some(r) = s.downcast_mut::<Ropes>() {
            ropes = &mut r.ropes[..];
        }
    }
    (SphereSystems { rigid, particles }, cloth, ropes)
}

impl World {
    /// Reserves the contact pass's buffers for the built systems and checks its SPOOK
    /// parameters at the scene's step (an error names the parameter).
    pub(super) fn prepare_collide(&mut self) -> Result<(), String> {
        let Some(mut c) = self.collide.take() else {
            return Ok(());
        };
        let (spheres, cloth, ropes) = parts(&mut self.systems);
        let checked = crate::couple::contacts::spook_params(self.dt, &spheres.config()).map(drop);
        c.reserve(&spheres, cloth.as_deref(), ropes);
        self.collide = Some(c);
        checked
    }

    /// The systems' steps around the particle–sphere contacts (module docs).
    pub(super) fn step_colliding(&mut self, report: &mut StepReport) -> Result<(), Failure> {
        let Some(mut c) = self.collide.take() else {
            return Ok(());
        };
        let out = self.step_around(&mut c, report);
        self.collide = Some(c);
        out
    }

    fn step_around(
        &mut self,
        c: &mut crate::couple::SphereContacts,
        report: &mut StepReport,
    ) -> Result<(), Failure> {
        let dt = self.dt;
        {
            let (_, cloth, ropes) = parts(&mut self.systems);
            c.begin(cloth.as_deref(), ropes);
        }
        let late_ropes = c.late_ropes();
        let is = |s: &dyn System, name: &str| s.name() == name;
        let sphere_system = |s: &dyn System| is(s, "rigid") || is(s, "particles");
        // The systems whose particles step before the spheres.
        for i in 0..self.systems.len() {
            let s = &*self.systems[i];
            if sphere_system(s) || (late_ropes && is(s, "rope")) {
                continue;
            }
            self.step_system(i, report)?;
        }
        let fail = |(subsystem, reason): (&'static str, String)| Failure::new(subsystem, reason);
        {
            let (mut spheres, cloth, ropes) = parts(&mut self.systems);
            c.solve(dt, &mut spheres, cloth, ropes).map_err(fail)?;
            report.contacts += c.contacts;
        }
        for name in ["particles", "rigid", "rope"] {
            if name == "rope" && !late_ropes {
                continue;
            }
            if let Some(i) = self.systems.iter().position(|s| is(&**s, name)) {
                self.step_system(i, report)?;
            }
        }
        let (mut spheres, cloth, ropes) = parts(&mut self.systems);
        c.settle(dt, &mut spheres, cloth, ropes).map_err(fail)?;
        Ok(())
    }
}

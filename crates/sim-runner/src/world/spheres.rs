//! The sphere systems in the world: the particle system (`[particles]`) and the rigid spheres
//! (`[rigid]`).

use super::system::{Failure, Others, System, energy_failure, energy_finite, refused};
use super::{Param, StepReport, check_pairs};
use crate::error::RunError;
use crate::snapshot::{Snapshot, StateHasher};
use vsim_math::{PhaseTimes, Real, Vec3};
use vsim_rigid::{ContactMethod, ParticleSystem, RigidError, RigidSpheres};

/// The failure of a sphere system's step.
fn failed(subsystem: &'static str, e: RigidError) -> Failure {
    match e {
        RigidError::Diverged(d) => Failure::new(subsystem, d.what("sphere")),
        other => Failure::new(subsystem, other.to_string()),
    }
}

/// `[particles]`: impulses with exact free flight; the phases' times of the last step (zero
/// while timings are off).
pub(crate) struct Particles(pub(crate) ParticleSystem, pub(crate) PhaseTimes);

impl System for Particles {
    fn name(&self) -> &'static str {
        "particles"
    }

    fn step(
        &mut self,
        dt: Real,
        _others: &mut Others<'_>,
        report: &mut StepReport,
    ) -> Result<(), Failure> {
        let p = &mut self.0;
        let s = p.step(dt).map_err(|e| failed("particles", e))?;
        check_pairs(s.candidate_pairs, p.len()).map_err(|r| Failure::new("particles", r))?;
        report.contacts += s.contacts;
        report.impacts += s.impacts;
        report.candidate_pairs += s.candidate_pairs;
        report.max_penetration = report.max_penetration.max(s.max_penetration);
        report.max_penetration_ratio = report.max_penetration_ratio.max(s.max_penetration_ratio);
        self.1 = s.phases;
        report.phases += s.phases;
        Ok(())
    }

    fn set_timings(&mut self, on: bool) {
        self.0.set_timings(on);
    }

    fn phase_times(&self) -> Option<PhaseTimes> {
        Some(self.1)
    }

    fn check_energy(&self, g: Vec3) -> Result<(), Failure> {
        let p = &self.0;
        if energy_finite(p.masses(), p.positions(), p.velocities(), g) {
            Ok(())
        } else {
            Err(Failure::new(
                "particles",
                energy_failure(p.kinetic_energy(), p.potential_energy()),
            ))
        }
    }

    fn body_count(&self) -> usize {
        self.0.len()
    }

    fn for_each_body(&self, first: usize, f: &mut dyn FnMut(usize, Vec3, Vec3, Real)) {
        let p = &self.0;
        let (x, v, r) = (p.positions(), p.velocities(), p.radii());
        for i in 0..p.len() {
            f(first + i, x[i], v[i], r[i]);
        }
    }

    fn for_each_body_mass(&self, first: usize, f: &mut dyn FnMut(usize, Real, bool)) {
        for (i, &m) in self.0.masses().iter().enumerate() {
            f(first + i, m, false);
        }
    }

    fn kinetic_energy(&self) -> Real {
        self.0.kinetic_energy()
    }

    fn potential_energy(&self) -> Real {
        self.0.potential_energy()
    }

    fn drag(&mut self, i: usize, pull: &dyn Fn(Vec3) -> Vec3) -> Result<(), String> {
        let v = pull(self.0.positions()[i]);
        self.0.set_velocity(i, v).map_err(|e| e.to_string())
    }

    fn save(&self, s: &mut Snapshot) {
        s.particles = Some(self.0.state());
    }

    fn restore(&mut self, s: &Snapshot) -> Result<(), RunError> {
        match &s.particles {
            Some(st) => self.0.set_state(st).map_err(|e| refused("particles", &e)),
            None => Ok(()),
        }
    }

    fn hash(&self, h: &mut StateHasher) {
        h.vecs(self.0.positions());
        h.vecs(self.0.velocities());
    }
}

/// The rigid contact methods (the `rigid.solver` values), as the scene's `[rigid] solver` and
/// `direct_chains` name them: per island by the auto rule, projected Gauss–Seidel everywhere,
/// the same with chain islands solved exactly, every island exactly.
const RIGID_SOLVER_CHOICES: [&str; 4] = ["auto", "pgs", "pgs+direct_chains", "direct"];
/// The [`ContactMethod`] of each of [`RIGID_SOLVER_CHOICES`].
const RIGID_METHODS: [ContactMethod; 4] = [
    ContactMethod::Auto,
    ContactMethod::Pgs,
    ContactMethod::PgsDirectChains,
    ContactMethod::Direct,
];

/// `[rigid]`: SPOOK contacts.
pub(crate) struct Rigid {
    pub(crate) sys: RigidSpheres,
    /// Smallest radius of the rigid spheres (penetration is reported relative to it).
    pub(crate) min_radius: Real,
    /// The phases' times of the last step (zero while timings are off).
    pub(crate) phases: PhaseTimes,
}

impl System for Rigid {
    fn name(&self) -> &'static str {
        "rigid"
    }

    fn step(
        &mut self,
        dt: Real,
        _others: &mut Others<'_>,
        report: &mut StepReport,
    ) -> Result<(), Failure> {
        let r = &mut self.sys;
        let s = r.step(dt).map_err(|e| failed("rigid", e))?;
        check_pairs(s.candidate_pairs, r.len()).map_err(|r| Failure::new("rigid", r))?;
        report.contacts += s.contacts;
        report.candidate_pairs += s.candidate_pairs;
        report.iterations += s.iterations;
        report.rigid_solve = Some(s.solve);
        report.analyses += s.analyses;
        self.phases = s.phases;
        report.phases += s.phases;
        report.max_penetration = report.max_penetration.max(s.max_penetration);
        report.max_penetration_ratio = report
            .max_penetration_ratio
            .max(s.max_penetration / self.min_radius);
        Ok(())
    }

    fn body_count(&self) -> usize {
        self.sys.len()
    }

    fn for_each_body(&self, first: usize, f: &mut dyn FnMut(usize, Vec3, Vec3, Real)) {
        let rb = &self.sys;
        let (x, v, r) = (rb.positions(), rb.velocities(), rb.radii());
        for i in 0..rb.len() {
            f(first + i, x[i], v[i], r[i]);
        }
    }

    fn for_each_body_mass(&self, first: usize, f: &mut dyn FnMut(usize, Real, bool)) {
        for (i, &m) in self.sys.masses().iter().enumerate() {
            f(first + i, m, false);
        }
    }

    fn kinetic_energy(&self) -> Real {
        self.sys.kinetic_energy()
    }

    fn potential_energy(&self) -> Real {
        self.sys.potential_energy()
    }

    fn params(&self, v: &mut Vec<Param>) {
        let c = self.sys.config();
        v.push(Param {
            name: "rigid.iterations",
            value: Real::from(c.iterations),
            min: 1.0,
            max: 1e5,
            log: true,
            integer: true,
            choices: &[],
        });
        v.push(Param {
            name: "rigid.solver",
            value: RIGID_METHODS
                .iter()
                .position(|&m| m == c.method())
                .unwrap_or(0) as Real,
            min: 0.0,
            max: (RIGID_METHODS.len() - 1) as Real,
            log: false,
            integer: true,
            choices: &RIGID_SOLVER_CHOICES,
        });
    }

    fn set_param(&mut self, name: &str, value: Real) -> Option<Result<(), RunError>> {
        let mut c = *self.sys.config();
        match name {
            "rigid.iterations" => c.iterations = value as u32,
            "rigid.solver" => {
                // `PgsDirectChains` is spelt `Pgs` + `direct_chains`, as in a scene.
                let m = RIGID_METHODS[value as usize];
                c.direct_chains = m == ContactMethod::PgsDirectChains;
                c.solver = if c.direct_chains {
                    ContactMethod::Pgs
                } else {
                    m
                };
            }
            _ => return None,
        }
        Some(
            self.sys
                .set_config(c)
                .map_err(|e| RunError::Usage(e.to_string())),
        )
    }

    fn drag(&mut self, i: usize, pull: &dyn Fn(Vec3) -> Vec3) -> Result<(), String> {
        let v = pull(self.sys.positions()[i]);
        self.sys.set_velocity(i, v).map_err(|e| e.to_string())
    }

    fn save(&self, s: &mut Snapshot) {
        s.rigid = Some(self.sys.state());
    }

    fn restore(&mut self, s: &Snapshot) -> Result<(), RunError> {
        match &s.rigid {
            Some(st) => self.sys.set_state(st).map_err(|e| refused("rigid", &e)),
            None => Ok(()),
        }
    }

    fn set_timings(&mut self, on: bool) {
        self.sys.set_timings(on);
    }

    fn phase_times(&self) -> Option<PhaseTimes> {
        Some(self.phases)
    }

    fn hash(&self, h: &mut StateHasher) {
        let r = &self.sys;
        h.vecs(r.positions());
        h.vecs(r.velocities());
        h.vecs(r.angular_velocities());
        h.u64(r.orientations().len() as u64);
        for q in r.orientations() {
            for c in q.to_array() {
                h.real(c);
            }
        }
    }
}

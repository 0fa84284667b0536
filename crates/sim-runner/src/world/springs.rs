//! The mass–spring systems in the world: the cloth (`[cloth]`) and the general spring system
//! (`[springs]`), one type with the cloth's live parameters switched on.

use super::system::{Failure, Others, System, energy_failure, energy_finite, refused};
use super::{MeshView, Param, StepReport};
use crate::error::RunError;
use crate::snapshot::{Snapshot, StateHasher};
use vsim_math::{PhaseTimes, Real, Vec3};
use vsim_springs::{Integrator, SpringError, SpringSystem};

/// The cloth integrators by name, in [`Integrator::ALL`]'s order (the `cloth.integrator` values).
const INTEGRATOR_CHOICES: [&str; Integrator::ALL.len()] = {
    let mut names = [""; Integrator::ALL.len()];
    let mut i = 0;
    while i < names.len() {
        names[i] = Integrator::ALL[i].name();
        i += 1;
    }
    names
};

/// Which of the two spring systems.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    /// `[cloth]`: a mesh in the frame view, the stiffness factor and integrator live.
    Cloth,
    /// `[springs]`: particles and springs, no live parameters.
    Springs,
}

/// A spring system and the substeps it takes in one world step.
pub(crate) struct Springs {
    pub(crate) kind: Kind,
    pub(crate) sys: SpringSystem,
    /// Substeps inside one world step (1 unless a plan says otherwise).
    pub(crate) substeps: u32,
    /// The cloth's stiffness relative to the scene's (1 for `[springs]`).
    pub(crate) factor: Real,
    /// The phases' times of the last world step, summed over its substeps (zero while timings
    /// are off).
    pub(crate) phases: PhaseTimes,
}

impl Springs {
    pub(crate) fn new(kind: Kind, sys: SpringSystem) -> Self {
        Self {
            kind,
            sys,
            substeps: 1,
            factor: 1.0,
            phases: PhaseTimes::default(),
        }
    }
}

impl System for Springs {
    fn name(&self) -> &'static str {
        match self.kind {
            Kind::Cloth => "cloth",
            Kind::Springs => "springs",
        }
    }

    fn step(
        &mut self,
        dt: Real,
        _others: &mut Others<'_>,
        report: &mut StepReport,
    ) -> Result<(), Failure> {
        let name = self.name();
        let h = dt / Real::from(self.substeps);
        let mut contacts = 0;
        self.phases = PhaseTimes::default();
        for _ in 0..self.substeps {
            let s = self.sys.step(h).map_err(|e| match e {
                SpringError::Diverged(d) => Failure::new(name, d.what("particle")),
                other => Failure::new(name, other.to_string()),
            })?;
            contacts = s.contacts as usize;
            self.phases += s.phases;
        }
        report.contacts += contacts;
        report.phases += self.phases;
        Ok(())
    }

    fn set_timings(&mut self, on: bool) {
        self.sys.set_timings(on);
    }

    fn phase_times(&self) -> Option<PhaseTimes> {
        Some(self.phases)
    }

    fn check_energy(&self, g: Vec3) -> Result<(), Failure> {
        let c = &self.sys;
        if energy_finite(c.masses(), c.positions(), c.velocities(), g) {
            Ok(())
        } else {
            Err(Failure::new(
                self.name(),
                energy_failure(c.kinetic_energy(), c.potential_energy()),
            ))
        }
    }

    fn body_count(&self) -> usize {
        self.sys.positions().len()
    }

    fn for_each_body(&self, first: usize, f: &mut dyn FnMut(usize, Vec3, Vec3, Real)) {
        let c = &self.sys;
        for (i, (x, v)) in c.positions().iter().zip(c.velocities()).enumerate() {
            f(first + i, *x, *v, 0.0);
        }
    }

    fn for_each_body_mass(&self, first: usize, f: &mut dyn FnMut(usize, Real, bool)) {
        let c = &self.sys;
        for (i, &m) in c.masses().iter().enumerate() {
            f(first + i, m, c.is_pinned(i) == Some(true));
        }
    }

    fn for_each_mesh(&self, first: usize, f: &mut dyn FnMut(MeshView<'_>)) {
        if self.kind == Kind::Cloth {
            f(MeshView {
                subsystem: "cloth",
                first_body: first,
                positions: self.sys.positions(),
                triangles: self.sys.triangles(),
            });
        }
    }

    fn kinetic_energy(&self) -> Real {
        self.sys.kinetic_energy()
    }

    fn potential_energy(&self) -> Real {
        self.sys.potential_energy()
    }

    fn params(&self, v: &mut Vec<Param>) {
        if self.kind != Kind::Cloth {
            return;
        }
        v.push(Param {
            name: "cloth.stiffness_factor",
            value: self.factor,
            min: 0.01,
            max: 5000.0,
            log: true,
            integer: false,
            choices: &[],
        });
        let current = Integrator::ALL
            .iter()
            .position(|&i| i == self.sys.config().integrator)
            .unwrap_or(0);
        v.push(Param {
            name: "cloth.integrator",
            value: current as Real,
            min: 0.0,
            max: (Integrator::ALL.len() - 1) as Real,
            log: false,
            integer: true,
            choices: &INTEGRATOR_CHOICES,
        });
    }

    fn set_param(&mut self, name: &str, value: Real) -> Option<Result<(), RunError>> {
        if self.kind != Kind::Cloth {
            return None;
        }
        match name {
            "cloth.stiffness_factor" => Some(
                self.sys
                    .scale_stiffness(value / self.factor)
                    .map(|()| self.factor = value)
                    .map_err(|e| RunError::Usage(e.to_string())),
            ),
            "cloth.integrator" => {
                self.sys.set_integrator(Integrator::ALL[value as usize]);
                Some(Ok(()))
            }
            _ => None,
        }
    }

    fn drag(&mut self, i: usize, pull: &dyn Fn(Vec3) -> Vec3) -> Result<(), String> {
        let v = pull(self.sys.positions()[i]);
        self.sys.set_velocity(i, v).map_err(|e| e.to_string())
    }

    fn save(&self, s: &mut Snapshot) {
        let state = Some(self.sys.state());
        match self.kind {
            Kind::Cloth => {
                s.cloth = state;
                s.world.cloth_factor = self.factor;
                s.world.cloth_substeps = self.substeps;
            }
            Kind::Springs => {
                s.springs = state;
                s.world.springs_substeps = self.substeps;
            }
        }
    }

    fn restore(&mut self, s: &Snapshot) -> Result<(), RunError> {
        let (state, substeps) = match self.kind {
            Kind::Cloth => (&s.cloth, s.world.cloth_substeps),
            Kind::Springs => (&s.springs, s.world.springs_substeps),
        };
        if let Some(st) = state {
            self.sys
                .set_state(st)
                .map_err(|e| refused(self.name(), &e))?;
        }
        self.substeps = substeps;
        if self.kind == Kind::Cloth {
            self.factor = s.world.cloth_factor;
        }
        Ok(())
    }

    fn hash(&self, h: &mut StateHasher) {
        h.vecs(self.sys.positions());
        h.vecs(self.sys.velocities());
    }
}

//! `vsim.World`: a scene's running world, its state as NumPy arrays, parameters, plan and
//! pictures.
//!
//! ## Arrays and copies
//!
//! The world steps its systems' state in place, so a NumPy view of it would change (or, after
//! a re-plan, dangle) under the caller; and a view would need `unsafe` code. Every array
//! accessor therefore copies the state once, into a `Vec` that is handed to NumPy without a
//! second copy ([`PyArray::from_vec`]); `positions(out=a)` and `velocities(out=a)` write into
//! the caller's C-contiguous `float64` array of shape `(n, 3)` instead, with no allocation (for
//! a loop that reads every step). Images are one `(height, width, 3)` `uint8` buffer, also moved
//! into NumPy.

use crate::errors::to_py;
use numpy::{
    PyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadwriteArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::{Path, PathBuf};
use vsim_math::{Real, Vec3};
use vsim_sim_runner::plan::Plan;
use vsim_sim_runner::{RunError, Scene, StepReport, World};

/// A scene's world, built (and planned, when the scene states an accuracy) as `vsim run`
/// builds it.
#[pyclass(name = "World", module = "vsim")]
pub struct PyWorld {
    scene: Scene,
    world: World,
    plan: Option<Plan>,
}

/// Builds `scene`'s world: planned for `steps` output steps (the scene's `world.steps` when
/// `None`) when `plan` is true, as written otherwise.
fn build(py: Python<'_>, scene: Scene, plan: bool, steps: Option<u64>) -> PyResult<PyWorld> {
    let steps = steps.unwrap_or(scene.steps);
    let built = py.detach(|| {
        if plan {
            vsim_sim_runner::plan::planned_world(&scene, steps)
        } else {
            World::new(&scene).map(|w| (w, None))
        }
    });
    let (world, plan) = built.map_err(|e| to_py(py, e))?;
    Ok(PyWorld { scene, world, plan })
}

/// Parses scene text; `name` stands for the file in messages.
fn parse(py: Python<'_>, name: &str, text: &[u8]) -> PyResult<Scene> {
    Scene::from_bytes(Path::new(name), text).map_err(|e| to_py(py, RunError::Scene(e)))
}

/// The state of every body in id order as an `(n, 3)` array, through `pick(position,
/// velocity)`; into `out` when given.
fn vectors<'py>(
    py: Python<'py>,
    world: &World,
    out: Option<PyReadwriteArray2<'py, f64>>,
    pick: fn(Vec3, Vec3) -> Vec3,
) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
    let n = world.body_count();
    match out {
        Some(mut a) => {
            let shape = a.shape().to_vec();
            if shape != [n, 3] {
                return Err(PyValueError::new_err(format!(
                    "out has shape {shape:?}; the world has {n} bodies: expected ({n}, 3)"
                )));
            }
            let slice = a
                .as_slice_mut()
                .map_err(|_| PyValueError::new_err("out must be a C-contiguous float64 array"))?;
            world.for_each_body(|i, x, v, _| {
                slice[3 * i..3 * i + 3].copy_from_slice(&pick(x, v).to_array());
            });
            Ok(None)
        }
        None => {
            let mut data = Vec::with_capacity(3 * n);
            world.for_each_body(|_, x, v, _| data.extend_from_slice(&pick(x, v).to_array()));
            Ok(Some(PyArray1::from_vec(py, data).reshape([n, 3])?))
        }
    }
}

/// A step report as a dict.
fn report_dict<'py>(py: Python<'py>, r: &StepReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("contacts", r.contacts)?;
    d.set_item("impacts", r.impacts)?;
    d.set_item("candidate_pairs", r.candidate_pairs)?;
    d.set_item("max_penetration", r.max_penetration)?;
    d.set_item("max_penetration_ratio", r.max_penetration_ratio)?;
    d.set_item("max_rel_violation", r.max_rel_violation)?;
    d.set_item("iterations", r.iterations)?;
    Ok(d)
}

/// The planner's choices as a list of dicts, one per planned system: `system`, `method`,
/// `substeps`, `iterations` (contacts and ropes), `predicted` (the predicted error,
/// penetration ratio or stretch, `None` when not predicted) and `budget`.
fn plan_list<'py>(py: Python<'py>, p: &Plan) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for s in &p.springs {
        let d = PyDict::new(py);
        d.set_item("system", s.system)?;
        d.set_item("method", s.chosen.0.name())?;
        d.set_item("substeps", s.chosen.1)?;
        d.set_item("iterations", py.None())?;
        d.set_item("predicted", s.predicted_error)?;
        d.set_item("budget", s.budget)?;
        out.append(d)?;
    }
    if let Some(c) = &p.contacts {
        let d = PyDict::new(py);
        d.set_item("system", "rigid")?;
        d.set_item("method", format!("{:?}", c.chosen.0).to_lowercase())?;
        d.set_item("substeps", c.chosen.1)?;
        d.set_item("iterations", c.chosen.2)?;
        d.set_item("predicted", c.predicted_penetration)?;
        d.set_item("budget", c.budget)?;
        out.append(d)?;
    }
    for r in &p.ropes {
        let d = PyDict::new(py);
        d.set_item("system", format!("rope {}", r.index))?;
        d.set_item("method", format!("{:?}", r.chosen.0).to_lowercase())?;
        d.set_item("substeps", r.chosen.1)?;
        d.set_item("iterations", r.chosen.2)?;
        d.set_item("predicted", r.predicted_stretch)?;
        d.set_item("budget", r.budget)?;
        out.append(d)?;
    }
    Ok(out)
}

/// The planner's report for the scene at `path` (what `vsim plan` prints), planned for
/// `steps` output steps (the scene's `world.steps` by default).
///
/// Raises `vsim.SceneError` for a scene that cannot be used.
#[pyfunction]
#[pyo3(signature = (path, steps = None))]
pub fn plan_text(py: Python<'_>, path: PathBuf, steps: Option<u64>) -> PyResult<String> {
    let scene = Scene::load(&path).map_err(|e| to_py(py, RunError::Scene(e)))?;
    if !vsim_sim_runner::plan::has_accuracy(&scene) {
        return Ok(format!(
            "{}: no accuracy stated; every system runs as configured\n",
            path.display()
        ));
    }
    let plan = py
        .detach(|| vsim_sim_runner::plan_scene(&scene, steps))
        .map_err(|e| to_py(py, e))?;
    Ok(plan.describe())
}

#[pymethods]
impl PyWorld {
    /// Loads the scene file at `path` and builds its world. With `plan=True` (the default) a
    /// scene that states an `[accuracy]` is planned for `steps` output steps (its
    /// `world.steps` by default) exactly as `vsim run` plans it, so the same scene gives the
    /// same bits here and in the CLI's CSV; `plan=False` runs every system as written.
    ///
    /// Raises `vsim.SceneError` (with `path`, `line`, `col`, `field`, `reason`).
    #[staticmethod]
    #[pyo3(signature = (path, plan = true, steps = None))]
    fn from_file(py: Python<'_>, path: PathBuf, plan: bool, steps: Option<u64>) -> PyResult<Self> {
        let scene = Scene::load(&path).map_err(|e| to_py(py, RunError::Scene(e)))?;
        build(py, scene, plan, steps)
    }

    /// Parses scene TOML text (`name` stands for the file in messages) and builds its world;
    /// `plan` and `steps` as in `from_file`.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<string>", plan = true, steps = None))]
    fn from_toml(
        py: Python<'_>,
        text: &str,
        name: &str,
        plan: bool,
        steps: Option<u64>,
    ) -> PyResult<Self> {
        let scene = parse(py, name, text.as_bytes())?;
        build(py, scene, plan, steps)
    }

    /// Builds a world from a scene given as a dict of the file's tables (`{"world": {"dt":
    /// 0.01, "steps": 100}, "cloth": {...}}`): written as TOML (`vsim.dict_to_toml`) and
    /// parsed as a file named `name`, so validation and messages are the file's (a
    /// `SceneError`'s line and column are those of that TOML text).
    #[staticmethod]
    #[pyo3(signature = (scene, name = "<dict>", plan = true, steps = None))]
    fn from_dict(
        py: Python<'_>,
        scene: &Bound<'_, PyDict>,
        name: &str,
        plan: bool,
        steps: Option<u64>,
    ) -> PyResult<Self> {
        let text = crate::dict::dict_to_toml(scene)?;
        let scene = parse(py, name, text.as_bytes())?;
        build(py, scene, plan, steps)
    }

    /// Advances `n` steps (the GIL is released meanwhile) and returns the last step's report
    /// (`contacts`, `impacts`, `candidate_pairs`, `max_penetration` in m,
    /// `max_penetration_ratio`, `max_rel_violation`, `iterations`).
    ///
    /// Raises `vsim.DivergedError` (with `step`, `time`, `subsystem`, `reason`) at the step
    /// that diverged; the world keeps the state the failing step left.
    #[pyo3(signature = (n = 1))]
    fn step<'py>(&mut self, py: Python<'py>, n: u64) -> PyResult<Bound<'py, PyDict>> {
        let world = &mut self.world;
        let last = py.detach(|| {
            let mut last = StepReport::default();
            for _ in 0..n {
                last = world.step()?;
            }
            Ok::<_, RunError>(last)
        });
        report_dict(py, &last.map_err(|e| to_py(py, e))?)
    }

    /// Runs `steps` steps and returns the time series of the energies, sampled at step 0 and
    /// every `every` steps: a dict of 1-D `float64` arrays `step`, `t` (s), `kinetic`,
    /// `potential` and `energy` (J). Raises `vsim.DivergedError` like `step`.
    #[pyo3(signature = (steps, every = 1))]
    fn trace<'py>(
        &mut self,
        py: Python<'py>,
        steps: u64,
        every: u64,
    ) -> PyResult<Bound<'py, PyDict>> {
        if every == 0 {
            return Err(PyValueError::new_err("every must be at least 1"));
        }
        let samples = usize::try_from(steps / every + 1)
            .map_err(|_| PyValueError::new_err("too many samples"))?;
        let world = &mut self.world;
        let series = py.detach(|| {
            let mut s: [Vec<Real>; 4] = std::array::from_fn(|_| Vec::with_capacity(samples));
            let record = |w: &World, s: &mut [Vec<Real>; 4]| {
                let (k, p) = (w.kinetic_energy(), w.potential_energy());
                s[0].push(w.step_count() as Real);
                s[1].push(w.time());
                s[2].push(k);
                s[3].push(p);
            };
            record(world, &mut s);
            for i in 1..=steps {
                world.step()?;
                if i % every == 0 {
                    record(world, &mut s);
                }
            }
            Ok::<_, RunError>(s)
        });
        let [step, t, kinetic, potential] = series.map_err(|e| to_py(py, e))?;
        let energy: Vec<Real> = kinetic.iter().zip(&potential).map(|(k, p)| k + p).collect();
        let d = PyDict::new(py);
        d.set_item("step", PyArray1::from_vec(py, step))?;
        d.set_item("t", PyArray1::from_vec(py, t))?;
        d.set_item("kinetic", PyArray1::from_vec(py, kinetic))?;
        d.set_item("potential", PyArray1::from_vec(py, potential))?;
        d.set_item("energy", PyArray1::from_vec(py, energy))?;
        Ok(d)
    }

    /// Every body's position, m, as an `(n, 3)` `float64` array in id order (the CSV's `id`);
    /// with `out`, written into that C-contiguous `(n, 3)` array and `None` returned.
    #[pyo3(signature = (out = None))]
    fn positions<'py>(
        &self,
        py: Python<'py>,
        out: Option<PyReadwriteArray2<'py, f64>>,
    ) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        vectors(py, &self.world, out, |x, _| x)
    }

    /// Every body's velocity, m/s, as `positions` does.
    #[pyo3(signature = (out = None))]
    fn velocities<'py>(
        &self,
        py: Python<'py>,
        out: Option<PyReadwriteArray2<'py, f64>>,
    ) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        vectors(py, &self.world, out, |_, v| v)
    }

    /// Every body's radius, m (0 for cloth, rope and spring particles).
    fn radii<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let mut r = Vec::with_capacity(self.world.body_count());
        self.world.for_each_body(|_, _, _, radius| r.push(radius));
        PyArray1::from_vec(py, r)
    }

    /// Every body's mass, kg (a pinned body keeps its given mass).
    fn masses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let mut m = Vec::with_capacity(self.world.body_count());
        self.world.for_each_body_mass(|_, mass, _| m.push(mass));
        PyArray1::from_vec(py, m)
    }

    /// Whether each body is pinned, as a `bool` array.
    fn pinned<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let mut p = Vec::with_capacity(self.world.body_count());
        self.world.for_each_body_mass(|_, _, pinned| p.push(pinned));
        PyArray1::from_vec(py, p)
    }

    /// The id range of each system's bodies, as slices into the arrays: `particles`, `rigid`,
    /// `cloth`, `rope 0`, `rope 1`, …, `springs` (only those the scene has).
    fn slices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let w = &self.world;
        let mut parts = vec![
            (
                "particles".to_string(),
                w.particles().map_or(0, |p| p.len()),
            ),
            ("rigid".to_string(), w.rigid().map_or(0, |r| r.len())),
            (
                "cloth".to_string(),
                w.cloth().map_or(0, |c| c.positions().len()),
            ),
        ];
        for (i, r) in w.ropes().iter().enumerate() {
            parts.push((format!("rope {i}"), r.positions().len()));
        }
        let before: usize = parts.iter().map(|p| p.1).sum();
        parts.push(("springs".to_string(), w.body_count() - before));
        let mut at = 0;
        for (name, len) in parts {
            if len > 0 {
                let s = pyo3::types::PySlice::new(py, at as isize, (at + len) as isize, 1);
                d.set_item(name, s)?;
            }
            at += len;
        }
        Ok(d)
    }

    /// The cloth's triangles as an `(m, 3)` `uint32` array of body ids, or `None` without a
    /// cloth.
    fn triangles<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<u32>>>> {
        let mut tris = None;
        self.world.for_each_mesh(|m| {
            let first = m.first_body as u32;
            let flat: Vec<u32> = m
                .triangles
                .iter()
                .flat_map(|t| t.map(|i| i + first))
                .collect();
            tris = Some((flat, m.triangles.len()));
        });
        tris.map(|(flat, m)| PyArray1::from_vec(py, flat).reshape([m, 3]))
            .transpose()
    }

    /// Steps taken so far.
    #[getter]
    fn step_count(&self) -> u64 {
        self.world.step_count()
    }

    /// Simulated time, s.
    #[getter]
    fn time(&self) -> Real {
        self.world.time()
    }

    /// The time step, s (the `dt` parameter).
    #[getter]
    fn dt(&self) -> Real {
        self.world.dt()
    }

    /// Number of bodies over all systems.
    #[getter]
    fn body_count(&self) -> usize {
        self.world.body_count()
    }

    /// The systems the scene names (`particles`, `rigid`, `cloth`, `rope`, `springs`).
    #[getter]
    fn systems(&self) -> Vec<&'static str> {
        self.world.systems()
    }

    /// Kinetic energy, J.
    #[getter]
    fn kinetic_energy(&self) -> Real {
        self.world.kinetic_energy()
    }

    /// Potential energy (gravity and springs), J.
    #[getter]
    fn potential_energy(&self) -> Real {
        self.world.potential_energy()
    }

    /// Total energy `kinetic + potential`, J (the sum `vsim run` reports).
    #[getter]
    fn energy(&self) -> Real {
        self.world.kinetic_energy() + self.world.potential_energy()
    }

    /// The scene's `world.steps`.
    #[getter]
    fn scene_steps(&self) -> u64 {
        self.scene.steps
    }

    /// The scene file's path (or the name given for text and dicts).
    #[getter]
    fn path(&self) -> String {
        self.scene.path.display().to_string()
    }

    /// The live parameters: a list of dicts `name`, `value`, `min`, `max`, `log`, `integer`,
    /// `choices` (names of the values `0, 1, …` for a choice, else empty).
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for p in self.world.params() {
            let d = PyDict::new(py);
            d.set_item("name", p.name)?;
            d.set_item("value", p.value)?;
            d.set_item("min", p.min)?;
            d.set_item("max", p.max)?;
            d.set_item("log", p.log)?;
            d.set_item("integer", p.integer)?;
            d.set_item("choices", p.choices.to_vec())?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The current value of parameter `name`. Raises `KeyError` for an unknown name.
    fn param(&self, name: &str) -> PyResult<Real> {
        self.world
            .params()
            .into_iter()
            .find(|p| p.name == name)
            .map(|p| p.value)
            .ok_or_else(|| pyo3::exceptions::PyKeyError::new_err(name.to_string()))
    }

    /// Sets parameter `name` from the next step on (`dt`, `cloth.stiffness_factor`,
    /// `cloth.integrator` (an index into its `choices`, or the integrator's name), …; see
    /// `params()`). Raises `ValueError` for an unknown name or a value out of range.
    fn set_param(&mut self, py: Python<'_>, name: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let v: Real = match value.extract::<String>() {
            Ok(choice) => {
                let params = self.world.params();
                let p = params
                    .iter()
                    .find(|p| p.name == name)
                    .ok_or_else(|| PyValueError::new_err(format!("unknown parameter {name:?}")))?;
                let i = p.choices.iter().position(|c| *c == choice).ok_or_else(|| {
                    PyValueError::new_err(format!(
                        "{name}: {choice:?} is not one of {:?}",
                        p.choices
                    ))
                })?;
                i as Real
            }
            Err(_) => value.extract()?,
        };
        self.world.set_param(name, v).map_err(|e| to_py(py, e))
    }

    /// The planner's report (what `vsim plan` and `vsim run` print), or `None` when the world
    /// was built without a plan (no `[accuracy]`, or `plan=False`).
    #[getter]
    fn plan(&self) -> Option<String> {
        self.plan.as_ref().map(Plan::describe)
    }

    /// The planner's choices, one dict per planned system (`system`, `method`, `substeps`,
    /// `iterations`, `predicted`, `budget`); empty without a plan.
    #[getter]
    fn plan_choices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        match &self.plan {
            Some(p) => plan_list(py, p),
            None => Ok(PyList::empty(py)),
        }
    }

    /// The FNV-1a hash of the whole world state's bits (`vsim run --record` writes it per
    /// step): equal hashes, equal states.
    fn state_hash(&self) -> u64 {
        self.world.state_hash()
    }

    /// The current frame drawn as `vsim render` draws it: a `(height, width, 3)` `uint8` RGB
    /// array, rows top to bottom, the camera fitted to this frame. Sides in 16..=4096.
    #[pyo3(signature = (width = 640, height = 480))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: usize,
        height: usize,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let world = &self.world;
        let (rgb, _) = py
            .detach(|| vsim_render::render_frame(world, None, width, height))
            .map_err(|e| to_py(py, e))?;
        PyArray::from_vec(py, rgb).reshape([height, width, 3])
    }

    /// Writes the current frame (as `render`) to the PNG file `path`, whole or not at all: into
    /// a temporary file beside it, renamed into place when complete. Raises `OSError` when it
    /// cannot be written, `ValueError` for a path that does not end in `.png`.
    #[pyo3(signature = (path, width = 640, height = 480))]
    fn save_png(&self, py: Python<'_>, path: PathBuf, width: usize, height: usize) -> PyResult<()> {
        if vsim_render::Format::of(&path).ok() != Some(vsim_render::Format::Png) {
            return Err(PyValueError::new_err(format!(
                "{}: the file must end in .png",
                path.display()
            )));
        }
        let world = &self.world;
        let bytes = py.detach(|| {
            let (rgb, _) = vsim_render::render_frame(world, None, width, height)?;
            vsim_render::encode::png(width, height, &rgb).map_err(|source| RunError::Output {
                path: path.clone(),
                source,
            })
        });
        let bytes = bytes.map_err(|e| to_py(py, e))?;
        vsim_sim_runner::output::write_atomic(&path, &bytes)
            .map_err(|e| PyOSError::new_err(format!("{}: cannot write: {e}", path.display())))
    }

    fn __repr__(&self) -> String {
        format!(
            "<vsim.World {} ({}; {} bodies) at step {}, t = {} s>",
            self.scene.path.display(),
            self.world.systems().join(", "),
            self.world.body_count(),
            self.world.step_count(),
            self.world.time()
        )
    }
}

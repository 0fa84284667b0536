#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
//!
//! ## How a picture is made
//!
//! The scene is run first, and a [`Snapshot`] of the frame view is kept every `every` steps;
//! the default camera is then fitted to everything the run touched (bodies over all frames,
//! boxes, static spheres), and each frame is drawn by a small software rasteriser:
//!
//! - spheres as discs shaded per pixel by the Lambert model with a specular highlight,
//! - cloth triangles flat-shaded by their normal (the two sides in two colours),
//! - ropes as lines with a dot per particle,
//! - boxes as wireframe edges (with their far walls faintly filled when they are `walls`),
//!   planes as a grid patch around the scene,
//!
//! painted far to near (the painter's algorithm), supersampled 2 × 2. A PNG holds the last
//! frame, a GIF the animation. The same scene and options give the same bytes.

pub mod camera;
pub mod canvas;
pub mod draw;
pub mod encode;
pub mod snapshot;

pub use camera::Camera;
pub use snapshot::Snapshot;

use std::path::Path;
use vsim_math::Aabb;
use vsim_sim_runner::scene::obstacles::Obstacles;
use vsim_sim_runner::{RunError, Scene, World};

/// Frames when `--frames` is not given (at most).
pub const DEFAULT_FRAMES: u64 = 150;
/// Largest number of frames.
pub const MAX_FRAMES: u64 = 5_000;
/// Smallest image side, pixels.
pub const MIN_SIDE: usize = 16;
/// Largest image side, pixels.
pub const MAX_SIDE: usize = 4096;

/// The image formats, chosen by the output file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// One still picture: the last frame.
    Png,
    /// A looping animation of every frame.
    Gif,
}

impl Format {
    /// The format of `path` by its extension (`.png` or `.gif`, any case).
    ///
    /// # Errors
    /// [`RunError::Usage`] for any other extension.
    pub fn of(path: &Path) -> Result<Self, RunError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("png") => Ok(Self::Png),
            Some("gif") => Ok(Self::Gif),
            _ => Err(RunError::Usage(format!(
                "--out {}: the file must end in .png or .gif",
                path.display()
            ))),
        }
    }
}

/// Options of one render.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Frames to draw (step 0 is the first); default `1 + ⌈steps / every⌉` (at most 150), with
    /// `steps` the scene's `world.steps`, the last frame at step `steps` itself (the interval
    /// before it may be shorter than `every`). Given, frame `i` is at step `i × every`.
    pub frames: Option<u64>,
    /// Steps between frames; default `max(round(1 / (30 dt)), ⌈steps / 149⌉)`: about 30 frames
    /// per simulated second, fewer when needed so the default frames span the scene's whole
    /// run.
    pub every: Option<u64>,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// The camera; fitted to the scene when `None`.
    pub camera: Option<Camera>,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            frames: None,
            every: None,
            width: 640,
            height: 480,
            camera: None,
        }
    }
}

/// Parses `WxH` (`640x480`).
///
/// # Errors
/// [`RunError::Usage`] unless both sides are integers in `16..=4096`.
pub fn parse_size(text: &str) -> Result<(usize, usize), RunError> {
    let bad = || {
        RunError::Usage(format!(
            "--size {text:?}: expected WxH with both sides in {MIN_SIDE}..={MAX_SIDE}"
        ))
    };
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: usize = w.trim().parse().map_err(|_| bad())?;
    let h: usize = h.trim().parse().map_err(|_| bad())?;
    if !(MIN_SIDE..=MAX_SIDE).contains(&w) || !(MIN_SIDE..=MAX_SIDE).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// What a render produced.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSummary {
    /// Frames drawn into the file (1 for a PNG).
    pub frames: u64,
    /// Steps simulated.
    pub steps: u64,
    /// The camera used.
    pub camera: Camera,
    /// Size of the file, bytes.
    pub bytes: usize,
}

/// Renders `scene` into an image of `format`, returned as the file's bytes.
///
/// # Errors
/// [`RunError::Usage`] for options out of range, [`RunError::Diverged`] when the simulation
/// diverges, [`RunError::Scene`] when the world cannot be built.
pub fn render_bytes(
    scene: &Scene,
    options: &RenderOptions,
    format: Format,
) -> Result<(Vec<u8>, RenderSummary), RunError> {
    let (width, height) = (options.width, options.height);
    if !(MIN_SIDE..=MAX_SIDE).contains(&width) || !(MIN_SIDE..=MAX_SIDE).contains(&height) {
        return Err(RunError::Usage(format!(
            "image size {width}x{height}: both sides must be in {MIN_SIDE}..={MAX_SIDE}"
        )));
    }
    let every = match options.every {
        Some(0) => return Err(RunError::Usage("--every must be at least 1".into())),
        Some(k) => k,
        None => ((1.0 / (30.0 * scene.dt)).round() as u64)
            .max(scene.steps.div_ceil(DEFAULT_FRAMES - 1))
            .max(1),
    };
    let frames = match options.frames {
        Some(0) => return Err(RunError::Usage("--frames must be at least 1".into())),
        Some(n) if n > MAX_FRAMES => {
            return Err(RunError::Usage(format!(
                "--frames {n} exceeds the limit of {MAX_FRAMES}"
            )));
        }
        Some(n) => n,
        None => (1 + scene.steps.div_ceil(every)).min(DEFAULT_FRAMES),
    };
    let steps = match options.frames {
        // Default frames end on the scene's last step (or earlier when capped at 150 frames).
        None => scene.steps.min((frames - 1).saturating_mul(every)),
        Some(_) => (frames - 1)
            .checked_mul(every)
            .filter(|&s| s <= vsim_sim_runner::scene::MAX_STEPS)
            .ok_or_else(|| {
                RunError::Usage(format!(
                    "--frames {frames} × --every {every} exceeds the limit of {} steps",
                    vsim_sim_runner::scene::MAX_STEPS
                ))
            })?,
    };

    // Run, keeping what will be drawn and the region it covers.
    let (mut world, _) = vsim_sim_runner::plan::planned_world(scene, steps)?;
    let mut kept: Vec<Snapshot> = Vec::new();
    let mut bounds: Option<Aabb> = None;
    for frame in 0..frames {
        if frame > 0 {
            // Frame `frame` is at step `min(frame × every, steps)`.
            for _ in 0..every.min(steps - world.step_count()) {
                world.step()?;
            }
        }
        let s = Snapshot::capture(&world);
        if let Some(b) = s.bounds() {
            bounds = Some(bounds.map_or(b, |a| a.union(&b)));
        }
        if format == Format::Gif || frame + 1 == frames {
            kept.push(s);
        }
    }
    let obstacles = world.obstacles();
    let focus = focus(bounds, obstacles);
    let camera = options
        .camera
        .unwrap_or_else(|| Camera::fit(&focus, width as f64 / height as f64));
    let s = canvas::SUPERSAMPLE as f64;
    let view = camera.view(width as f64 * s, height as f64 * s);
    let picture =
        |snap: &Snapshot| draw::draw(snap, obstacles, &view, &focus, width, height).to_rgb8();
    let bytes = match format {
        Format::Png => encode::png(width, height, &picture(&kept[kept.len() - 1])),
        Format::Gif => {
            let delay = ((every as f64 * scene.dt * 100.0).round() as u16).max(2);
            encode::gif(width, height, kept.len(), delay, |i| picture(&kept[i]))
        }
    }
    .map_err(|e| RunError::Usage(format!("encoding the image failed: {e}")))?;
    let summary = RenderSummary {
        frames: if format == Format::Png { 1 } else { frames },
        steps,
        camera,
        bytes: bytes.len(),
    };
    Ok((bytes, summary))
}

/// The region a fitted camera shows: `bodies` (the bounds of what moves, if anything does),
/// their footprint on every plane, every box and every static sphere; the cube `[-1, 1]^3`
/// when there is nothing at all.
fn focus(bodies: Option<Aabb>, obstacles: &Obstacles) -> Aabb {
    let mut bounds = bodies;
    // The ground under what moves: the footprint of the bodies' region on every plane.
    if let Some(b) = bounds {
        for &(n, offset) in &obstacles.planes {
            for c in draw::corners(&b) {
                let foot = c - n * (n.dot(c) - offset);
                bounds = bounds.map(|a| a.grow(foot));
            }
        }
    }
    for &(b, _) in &obstacles.boxes {
        bounds = Some(bounds.map_or(b, |a| a.union(&b)));
    }
    for s in &obstacles.spheres {
        let b = s.aabb();
        bounds = Some(bounds.map_or(b, |a| a.union(&b)));
    }
    bounds.unwrap_or(Aabb::new(
        vsim_math::Vec3::splat(-1.0),
        vsim_math::Vec3::splat(1.0),
    ))
}

/// Draws the world's current frame view (bodies, cloth, ropes and the static obstacles) into
/// a `width × height` RGB image, 3 bytes per pixel, rows top to bottom, with `camera` or, when
/// `None`, a camera fitted to this frame. Returns the pixels and the camera used. The same
/// world state and arguments give the same bytes; the world is only read.
///
/// # Errors
/// [`RunError::Usage`] unless both sides are in `16..=4096`.
pub fn render_frame(
    world: &World,
    camera: Option<Camera>,
    width: usize,
    height: usize,
) -> Result<(Vec<u8>, Camera), RunError> {
    if !(MIN_SIDE..=MAX_SIDE).contains(&width) || !(MIN_SIDE..=MAX_SIDE).contains(&height) {
        return Err(RunError::Usage(format!(
            "image size {width}x{height}: both sides must be in {MIN_SIDE}..={MAX_SIDE}"
        )));
    }
    let snap = Snapshot::capture(world);
    let obstacles = world.obstacles();
    let focus = focus(snap.bounds(), obstacles);
    let camera = camera.unwrap_or_else(|| Camera::fit(&focus, width as f64 / height as f64));
    let s = canvas::SUPERSAMPLE as f64;
    let view = camera.view(width as f64 * s, height as f64 * s);
    let rgb = draw::draw(&snap, obstacles, &view, &focus, width, height).to_rgb8();
    Ok((rgb, camera))
}

/// Renders `scene` into `out` (`.png`: the last frame; `.gif`: the animation). The output is
/// checked and opened before the first step ([`vsim_sim_runner::output::file`]): a regular file is
/// written to a temporary file and renamed into place, a FIFO or a character device written
/// through.
///
/// # Errors
/// As [`render_bytes`]; [`RunError::Usage`] when `out` is the scene file; [`RunError::Output`]
/// when the file cannot be opened or written.
pub fn render(
    scene: &Scene,
    options: &RenderOptions,
    out: &Path,
) -> Result<RenderSummary, RunError> {
    use std::io::Write;
    let format = Format::of(out)?;
    let mut file = vsim_sim_runner::output::OutputFile::open(out, Some(&scene.path))?;
    let (bytes, summary) = render_bytes(scene, options, format)?;
    file.write_all(&bytes)
        .and_then(|()| file.commit())
        .map_err(|source| RunError::Output {
            path: out.to_path_buf(),
            source,
        })?;
    Ok(summary)
}

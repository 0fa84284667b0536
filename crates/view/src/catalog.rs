//! The scenes a viewer offers: one file, or every scene of a folder (`vsim view scenes/`),
//! picked from the page.

use std::path::Path;
use vsim_sim_runner::Scene;
use vsim_sim_runner::scene::MemoryLimit;
use vsim_sim_runner::{RunError, SceneError};

/// A named, validated scene.
#[derive(Clone, Debug)]
pub struct Entry {
    /// Its file name (`bounce.toml`).
    pub name: String,
    /// The scene.
    pub scene: Scene,
}

/// The scenes of a viewer, in the order the page lists them; never empty.
#[derive(Clone, Debug)]
pub struct Catalog {
    entries: Vec<Entry>,
}

/// Largest number of scenes a folder may offer (the rest are left out, in name order).
pub const MAX_SCENES: usize = 256;

impl Catalog {
    /// One scene, named `name`.
    #[must_use]
    pub fn single(name: impl Into<String>, scene: Scene) -> Self {
        Self {
            entries: vec![Entry {
                name: name.into(),
                scene,
            }],
        }
    }

    /// Every `*.toml` file of `dir` that loads within `limit` (each scene's memory estimate is
    /// held to it, as `vsim view FILE` holds one), sorted by name (at most [`MAX_SCENES`]), with
    /// the errors of those that do not (each names its file, line, column and field).
    ///
    /// # Errors
    /// [`RunError::Usage`] when the folder cannot be read or holds no scene that loads.
    pub fn from_dir(dir: &Path, limit: MemoryLimit) -> Result<(Self, Vec<SceneError>), RunError> {
        let read = std::fs::read_dir(dir)
            .map_err(|e| RunError::Usage(format!("cannot read {}: {e}", dir.display())))?;
        let mut paths: Vec<_> = read
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml") && p.is_file())
            .collect();
        paths.sort();
        paths.truncate(MAX_SCENES);
        let (mut entries, mut errors) = (Vec::new(), Vec::new());
        for p in paths {
            match Scene::load_with(&p, limit) {
                Ok(scene) => entries.push(Entry {
                    name: p
                        .file_name()
                        .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
                    scene,
                }),
                Err(e) => errors.push(e),
            }
        }
        if entries.is_empty() {
            return Err(RunError::Usage(format!(
                "{} holds no scene that loads ({} *.toml file(s) refused)",
                dir.display(),
                errors.len()
            )));
        }
        Ok((Self { entries }, errors))
    }

    /// The scenes.
    #[must_use]
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// Scene `i`, if there is one.
    #[must_use]
    pub fn get(&self, i: usize) -> Option<&Entry> {
        self.entries.get(i)
    }

    /// How many scenes.
    #[must_use]
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Never true (a catalog has at least one scene); for symmetry with `len`.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

//! Output sinks. Every file is written to a temporary name beside its target and renamed when
//! complete, so a run killed at any moment leaves either no file or a whole one.

use crate::World;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The CSV header `vsim run` writes.
pub const CSV_HEADER: &str = "step,t,id,x,y,z,vx,vy,vz";

/// A CSV trajectory: one row per body per written step.
///
/// Numbers are written in Rust's shortest round-trip form, so the file holds the exact `f64`
/// state and two runs of the same scene give byte-identical files.
pub struct CsvSink {
    target: PathBuf,
    tmp: PathBuf,
    out: BufWriter<File>,
}

impl CsvSink {
    /// Opens a temporary file beside `target` and writes the header.
    ///
    /// # Errors
    /// The I/O error of creating or writing the file.
    pub fn create(target: &Path) -> std::io::Result<Self> {
        let name = target
            .file_name()
            .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
        let tmp = target.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
        let mut out = BufWriter::with_capacity(1 << 16, File::create(&tmp)?);
        writeln!(out, "{CSV_HEADER}")?;
        Ok(Self {
            target: target.to_path_buf(),
            tmp,
            out,
        })
    }

    /// Appends the world's current state.
    ///
    /// # Errors
    /// The I/O error of writing.
    pub fn write_frame(&mut self, world: &World) -> std::io::Result<()> {
        let (step, t) = (world.step_count(), world.time());
        let mut result = Ok(());
        world.for_each_body(|id, x, v, _r| {
            if result.is_ok() {
                result = writeln!(
                    self.out,
                    "{step},{t},{id},{},{},{},{},{},{}",
                    x.x, x.y, x.z, v.x, v.y, v.z
                );
            }
        });
        result
    }

    /// Flushes, syncs and renames the file to its target name.
    ///
    /// # Errors
    /// The I/O error of flushing or renaming; the temporary file is removed then.
    pub fn finish(self) -> std::io::Result<()> {
        let Self { target, tmp, out } = self;
        let result = out
            .into_inner()
            .map_err(std::io::IntoInnerError::into_error)
            .and_then(|f| f.sync_all())
            .and_then(|()| std::fs::rename(&tmp, &target));
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        result
    }

    /// The file this sink will produce.
    #[must_use]
    pub fn target(&self) -> &Path {
        &self.target
    }
}

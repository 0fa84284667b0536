//! Output sinks. Every output path is checked and opened before the first step ([`mod@file`]):
//! a regular file is written to a temporary name beside its target and renamed when complete,
//! so a run killed at any moment leaves either the old file or a whole new one; a FIFO or a
//! character device is written through in place.

pub mod cleanup;
pub mod file;

pub use file::OutputFile;

use crate::World;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Writes `bytes` to `path` whole or not at all: into the temporary file `.NAME.PID.tmp` beside
/// it (registered, so a signal handler calling [`cleanup::remove_all_and_exit`] removes it),
/// synced, then renamed over `path`; on an error the temporary file is removed. For finished
/// files (xtask's CSVs, charts and reports); a run's outputs go through [`OutputFile`], which
/// also checks the path first and writes FIFOs and devices in place.
///
/// # Errors
/// The I/O error of creating, writing, syncing or renaming.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = cleanup::temp_name(path)?;
    let written = cleanup::create_registered(&tmp).and_then(|mut f| {
        f.write_all(bytes)?;
        f.sync_all()
    });
    match written.and_then(|()| cleanup::rename_registered(&tmp, path)) {
        Ok(()) => Ok(()),
        Err(e) => {
            cleanup::remove_registered(&tmp);
            Err(e)
        }
    }
}

/// The CSV header `vsim run` writes.
pub const CSV_HEADER: &str = "step,t,id,x,y,z,vx,vy,vz";

/// A CSV trajectory: one row per body per written step.
///
/// Numbers are written in Rust's shortest round-trip form, so the file holds the exact `f64`
/// state and two runs of the same scene give byte-identical files.
pub struct CsvSink {
    out: BufWriter<OutputFile>,
}

impl CsvSink {
    /// Writes the header into `file` (opened by [`OutputFile::open`]).
    ///
    /// # Errors
    /// The I/O error of writing.
    pub fn new(file: OutputFile) -> std::io::Result<Self> {
        let mut out = BufWriter::with_capacity(1 << 16, file);
        writeln!(out, "{CSV_HEADER}")?;
        Ok(Self { out })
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

    /// Flushes the buffer and commits the file ([`OutputFile::commit`]: synced and renamed to
    /// its target name, or flushed when written in place).
    ///
    /// # Errors
    /// The I/O error of flushing, syncing or renaming; a temporary file is removed then.
    pub fn finish(self) -> std::io::Result<()> {
        self.out
            .into_inner()
            .map_err(std::io::IntoInnerError::into_error)?
            .commit()
    }

    /// The output path as given.
    #[must_use]
    pub fn target(&self) -> &Path {
        self.out.get_ref().path()
    }
}

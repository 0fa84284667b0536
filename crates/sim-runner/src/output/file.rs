//! One output file, checked and opened before the run starts.
//!
//! The rules, in the order [`OutputFile::open`] applies them:
//!
//! 1. A symbolic link is followed (chains up to 40 links, relative links resolved against the
//!    link's own directory): the link stays, what it points to is written.
//! 2. An output that is the scene file itself (same device and inode: however the path is spelt,
//!    through `./`, `..`, a symlink or a hard link) is refused: [`RunError::Usage`], exit 2.
//! 3. A directory, a block device or a socket is refused: [`RunError::Output`], exit 1.
//! 4. A FIFO or a character device (`/dev/null`, `/dev/full`, a terminal) is opened for writing
//!    and written through in place: never replaced, never renamed over. Opening a FIFO waits
//!    for its reader, as any writer does. A write error (`/dev/full`'s `ENOSPC`) is exit 1.
//! 5. Anything else (a regular file, or a name that does not exist yet) is written to a
//!    temporary file `.NAME.PID.tmp` beside it, created now (so a missing directory or a
//!    missing permission fails before the first step), and renamed over the target once
//!    complete: a run stopped at any moment leaves the old file or the whole new one. Before
//!    that, temporary files of the same target left by processes that no longer run (`kill -9`)
//!    are removed.
//!
//! The temporary file is removed when the [`OutputFile`] is dropped without
//! [`commit`](OutputFile::commit) (every error path), and on SIGINT/SIGTERM by the `vsim`
//! binary's handler, which calls [`super::cleanup::remove_all_and_exit`].

use super::cleanup;
use crate::error::RunError;
use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};

/// Longest chain of symbolic links followed.
const MAX_LINKS: usize = 40;

/// An output file opened for writing: a temporary file to rename, or a stream written in place.
#[derive(Debug)]
pub struct OutputFile {
    /// The path as given (for messages).
    shown: PathBuf,
    /// The path written after following symlinks.
    target: PathBuf,
    /// The temporary file, for a regular target; `None` when written in place.
    tmp: Option<PathBuf>,
    file: File,
}

impl OutputFile {
    /// Checks `path` against the rules of the module documentation and opens it; `scene` is the
    /// scene file the output must not be.
    ///
    /// # Errors
    /// [`RunError::Usage`] when `path` is the scene file; [`RunError::Output`] when it is a
    /// directory, a block device or a socket, or the temporary file cannot be created.
    pub fn open(path: &Path, scene: Option<&Path>) -> Result<Self, RunError> {
        let err = |source| RunError::Output {
            path: path.to_path_buf(),
            source,
        };
        let target = resolve_links(path).map_err(err)?;
        let existing = match std::fs::metadata(&target) {
            Ok(m) => Some(m),
            Err(e) if e.kind() == io::ErrorKind::NotFound => None,
            Err(e) => return Err(err(e)),
        };
        if let (Some(m), Some(scene)) = (&existing, scene)
            && let Ok(s) = std::fs::metadata(scene)
            && (m.dev(), m.ino()) == (s.dev(), s.ino())
        {
            return Err(RunError::Usage(format!(
                "the output {} is the scene file {} (the same file); write the output elsewhere",
                path.display(),
                scene.display()
            )));
        }
        let refuse = |what: &str| {
            err(io::Error::other(format!(
                "is {what}; give a file name (or a FIFO or character device to write through)"
            )))
        };
        if let Some(m) = &existing {
            let t = m.file_type();
            if t.is_dir() {
                return Err(refuse("a directory"));
            }
            if t.is_block_device() {
                return Err(refuse("a block device"));
            }
            if t.is_socket() {
                return Err(refuse("a socket"));
            }
            if t.is_fifo() || t.is_char_device() {
                let file = OpenOptions::new().write(true).open(&target).map_err(err)?;
                return Ok(Self {
                    shown: path.to_path_buf(),
                    target,
                    tmp: None,
                    file,
                });
            }
        }
        let tmp = cleanup::temp_name(&target).map_err(err)?;
        cleanup::remove_stale(&target);
        let file = cleanup::create_registered(&tmp).map_err(err)?;
        Ok(Self {
            shown: path.to_path_buf(),
            target,
            tmp: Some(tmp),
            file,
        })
    }

    /// The open file to write into.
    pub fn file(&mut self) -> &mut File {
        &mut self.file
    }

    /// The path as given.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.shown
    }

    /// Whether the output is written in place (a FIFO or a character device).
    #[must_use]
    pub fn in_place(&self) -> bool {
        self.tmp.is_none()
    }

    /// Completes the file: a temporary file is synced and renamed over the target; a stream is
    /// flushed.
    ///
    /// # Errors
    /// The I/O error of syncing or renaming (the temporary file is removed then).
    pub fn commit(mut self) -> io::Result<()> {
        self.file.flush()?;
        match self.tmp.take() {
            None => Ok(()),
            Some(tmp) => {
                let result = self
                    .file
                    .sync_all()
                    .and_then(|()| cleanup::rename_registered(&tmp, &self.target));
                if result.is_err() {
                    cleanup::remove_registered(&tmp);
                }
                result
            }
        }
    }
}

impl Drop for OutputFile {
    fn drop(&mut self) {
        if let Some(tmp) = self.tmp.take() {
            cleanup::remove_registered(&tmp);
        }
    }
}

impl Write for OutputFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

/// Follows `path` through symbolic links to what it names (which may not exist yet).
fn resolve_links(path: &Path) -> io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = std::fs::read_link(&p)?;
                p = match p.parent() {
                    Some(dir) if link.is_relative() => dir.join(link),
                    _ => link,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(io::Error::other(format!(
        "more than {MAX_LINKS} symbolic links to follow"
    )))
}

//! Temporary output files: their names, the registry of the live ones, their removal on
//! SIGINT/SIGTERM/SIGHUP, and the removal of stale ones left by killed processes.
//!
//! A temporary file is named `.NAME.PID.tmp` beside its target `NAME`. Every one this process
//! creates is registered until it is renamed or removed; [`remove_all_and_exit`], which the
//! `vsim` binary's signal handler thread calls (with `signal-hook`, not a hand-written
//! `sigaction`), removes every registered file and exits with `128 + signal`. A rename and the
//! handler's removal take the same lock, so the target is either renamed whole or its temporary
//! file is removed, never both half-way.
//!
//! `kill -9` cannot be caught: the next [`remove_stale`] for the same target removes the
//! `.NAME.PID.tmp` files whose `PID` is not a running `vsim` process (read from `/proc`; where
//! `/proc` is absent nothing is removed).

use std::fs::{File, OpenOptions};
use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};

/// Temporary files this process created and has not yet renamed or removed.
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn live() -> MutexGuard<'static, Vec<PathBuf>> {
    LIVE.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The temporary name beside `target`: `.NAME.PID.tmp`.
///
/// # Errors
/// When `target` has no file name (`..`, `/`).
pub fn temp_name(target: &Path) -> io::Result<PathBuf> {
    let name = target.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            "the path names no file (it ends in `..` or `/`)",
        )
    })?;
    Ok(target.with_file_name(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    )))
}

/// Creates (or truncates) `tmp` and registers it for removal on a signal.
///
/// # Errors
/// The I/O error of creating the file.
pub fn create_registered(tmp: &Path) -> io::Result<File> {
    let mut live = live();
    let file = OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .open(tmp)?;
    live.push(tmp.to_path_buf());
    Ok(file)
}

/// Renames `tmp` over `target` and unregisters it.
///
/// # Errors
/// The I/O error of the rename.
pub fn rename_registered(tmp: &Path, target: &Path) -> io::Result<()> {
    let mut live = live();
    std::fs::rename(tmp, target)?;
    live.retain(|p| p != tmp);
    Ok(())
}

/// Removes `tmp` (if it is still there) and unregisters it.
pub fn remove_registered(tmp: &Path) {
    let mut live = live();
    let _ = std::fs::remove_file(tmp);
    live.retain(|p| p != tmp);
}

/// Removes every registered temporary file and exits the process with `code`, holding the
/// registry's lock, so that no rename can start after the removal. The `vsim` binary calls it
/// from its SIGINT/SIGTERM/SIGHUP handler thread with `128 + signal` (130 for Ctrl-C).
pub fn remove_all_and_exit(code: i32) -> ! {
    let live = live();
    for p in live.iter() {
        let _ = std::fs::remove_file(p);
    }
    std::process::exit(code);
}

/// Removes the temporary files `.NAME.PID.tmp` beside `target` whose `PID` is not a running
/// `vsim` process (and is not this one). Errors are ignored: a stale file that cannot be
/// removed stays, and the run goes on.
pub fn remove_stale(target: &Path) {
    let (Some(name), dir) = (target.file_name(), target.parent()) else {
        return;
    };
    if !Path::new("/proc/self").exists() {
        return;
    }
    let dir = match dir {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let prefix = format!(".{}.", name.to_string_lossy());
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let me = std::process::id();
    let my_comm = comm(me);
    for entry in entries.flatten() {
        let file = entry.file_name();
        let file = file.to_string_lossy();
        let Some(pid) = file
            .strip_prefix(&prefix)
            .and_then(|rest| rest.strip_suffix(".tmp"))
            .and_then(|pid| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid == me {
            continue;
        }
        let running = comm(pid).is_some_and(|c| Some(&c) == my_comm.as_ref());
        if !running && entry.file_type().is_ok_and(|t| t.is_file()) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// The command name of process `pid`, when it runs.
fn comm(pid: u32) -> Option<String> {
    std::fs::read_to_string(format!("/proc/{pid}/comm"))
        .ok()
        .map(|s| s.trim_end().to_owned())
}

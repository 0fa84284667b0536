//! `cargo xtask soak`: long runs of a rope, a cloth and a pit (10^6 steps each by default),
//! reporting memory and drift. Not part of CI: it takes tens of minutes.

use crate::util::Outcome;
use std::time::Instant;
use vsim_sim_runner::{Scene, World};

/// Peak resident memory of this process in KiB (`VmHWM`), where Linux reports it.
fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Current resident memory in KiB (`VmRSS`).
fn rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

pub fn main(steps: u64) -> Outcome {
    let root = crate::util::workspace_root();
    let mut ok = true;
    println!(
        "{:<24} {:>10} {:>10} {:>14} {:>14} {:>12} {:>12} {:>10}",
        "scene",
        "steps",
        "wall s",
        "energy start",
        "energy end",
        "max stretch",
        "max pen/r",
        "RSS KiB"
    );
    for name in ["rope_heavy_end.toml", "cloth_hanging.toml", "pit_300.toml"] {
        let scene = match Scene::load(&root.join("scenes").join(name)) {
            Ok(s) => s,
            Err(e) => {
                return Err(e.to_string());
            }
        };
        let mut world = match World::new(&scene) {
            Ok(w) => w,
            Err(e) => {
                return Err(e.to_string());
            }
        };
        let e0 = world.kinetic_energy() + world.potential_energy();
        let rss_after_first = {
            let _ = world.step();
            rss_kib()
        };
        let t0 = Instant::now();
        let (mut stretch, mut pen) = (0.0_f64, 0.0_f64);
        let mut failed = None;
        for _ in 1..steps {
            match world.step() {
                Ok(r) => {
                    stretch = stretch.max(r.max_rel_violation);
                    pen = pen.max(r.max_penetration_ratio);
                }
                Err(e) => {
                    failed = Some(e);
                    break;
                }
            }
        }
        let e1 = world.kinetic_energy() + world.potential_energy();
        let rss_end = rss_kib();
        println!(
            "{:<24} {:>10} {:>10.1} {:>14.6e} {:>14.6e} {:>12.3e} {:>12.3e} {:>10}",
            name,
            world.step_count(),
            t0.elapsed().as_secs_f64(),
            e0,
            e1,
            stretch,
            pen,
            rss_end.map_or_else(|| "?".into(), |r| r.to_string())
        );
        if let (Some(a), Some(b)) = (rss_after_first, rss_end)
            && b > a + 1024
        {
            println!("  memory grew from {a} KiB after the first step to {b} KiB");
            ok = false;
        }
        if let Some(e) = failed {
            println!("  stopped: {e}");
            ok = false;
        }
        if e1 > e0 + 1e-9 * e0.abs().max(1.0) && !name.starts_with("pit") {
            println!("  energy rose: {e0} -> {e1}");
        }
    }
    if let Some(p) = peak_rss_kib() {
        println!("peak RSS {p} KiB");
    }
    if ok {
        Ok(())
    } else {
        Err("a scene drifted or failed (see above)".into())
    }
}

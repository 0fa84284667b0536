//! `cargo xtask pictures`: renders every shipped scene to `docs/img/<scene>.png` (its last
//! frame) and `docs/img/<scene>.gif` for the README, with `vsim render`'s library entry point.
//! Rendering is deterministic, so rerunning it changes no byte unless a scene or the renderer
//! changed.

use crate::util::Outcome;
use vsim_render::{RenderOptions, render};
use vsim_sim_runner::Scene;

pub fn main(gif: bool) -> Outcome {
    let root = crate::util::workspace_root();
    let out_dir = root.join("docs/img");
    if let Err(e) = std::fs::create_dir_all(&out_dir) {
        return Err(format!("cannot create {}: {e}", out_dir.display()));
    }
    let mut paths: Vec<_> = match std::fs::read_dir(root.join("scenes")) {
        Ok(rd) => rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect(),
        Err(e) => {
            return Err(format!("cannot list scenes/: {e}"));
        }
    };
    paths.sort();
    let mut ok = true;
    for path in paths {
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let scene = match Scene::load(&path) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("xtask pictures: {e}");
                ok = false;
                continue;
            }
        };
        let mut formats = vec!["png"];
        if gif {
            formats.push("gif");
        }
        for ext in formats {
            let out = out_dir.join(format!("{stem}.{ext}"));
            let options = RenderOptions {
                width: 480,
                height: 360,
                ..RenderOptions::default()
            };
            match render(&scene, &options, &out) {
                Ok(_) => println!("wrote {}", out.display()),
                Err(e) => {
                    eprintln!("xtask pictures: {}: {e}", path.display());
                    ok = false;
                }
            }
        }
    }
    if ok {
        Ok(())
    } else {
        Err("some scenes could not be drawn (see above)".into())
    }
}

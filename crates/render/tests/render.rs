//! `vsim-render`: deterministic bytes, the picture shows the body where the camera says it is,
//! GIFs hold every frame (the command line's `vsim render` is tested in `crates/cli`).

use std::hash::{DefaultHasher, Hash, Hasher};
use std::path::{Path, PathBuf};
use vsim_render::{Camera, Format, RenderOptions, render, render_bytes, render_frame};
use vsim_sim_runner::Scene;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("render");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn hash(bytes: &[u8]) -> u64 {
    let mut h = DefaultHasher::new();
    bytes.hash(&mut h);
    h.finish()
}

fn decode_png(bytes: &[u8]) -> (usize, usize, Vec<u8>) {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, buf)
}

#[test]
fn same_scene_same_bytes_for_every_shipped_scene() {
    for name in ["bounce", "pit_300"] {
        let scene = Scene::load(&repo(&format!("scenes/{name}.toml"))).unwrap();
        let options = RenderOptions {
            frames: Some(12),
            every: Some(5),
            width: 160,
            height: 120,
            camera: None,
        };
        for format in [Format::Png, Format::Gif] {
            let (a, _) = render_bytes(&scene, &options, format).unwrap();
            let (b, _) = render_bytes(&scene, &options, format).unwrap();
            assert_eq!(hash(&a), hash(&b), "{name} {format:?}");
            assert_eq!(a, b);
        }
        // Through the file: same bytes again, and no temporary file left beside it.
        let out = scratch(&format!("{name}.png"));
        render(&scene, &options, &out).unwrap();
        let (mem, _) = render_bytes(&scene, &options, Format::Png).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), mem);
        let leftovers = std::fs::read_dir(out.parent().unwrap())
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .ends_with(".tmp")
            })
            .count();
        assert_eq!(leftovers, 0);
    }
}

#[test]
fn the_ball_is_drawn_where_the_camera_projects_it() {
    // bounce.toml: one ball of radius 0.1 m at (0, 1.1, 0), in free fall for the first frame.
    // Looking straight at its centre from 1 m away, its disc has radius
    // φ r / √(d² − r²) with φ = (H/2) / tan(20°): ≈ 66 px for H = 240.
    let scene = Scene::load(&repo("scenes/bounce.toml")).unwrap();
    let camera = Camera::parse("0,1.1,1:0,1.1,0").unwrap();
    let options = RenderOptions {
        frames: Some(1),
        every: Some(1),
        width: 320,
        height: 240,
        camera: Some(camera),
    };
    let (bytes, summary) = render_bytes(&scene, &options, Format::Png).unwrap();
    assert_eq!(summary.steps, 0);
    let (w, h, rgb) = decode_png(&bytes);
    assert_eq!((w, h), (320, 240));
    let px = |x: usize, y: usize| {
        let i = 3 * (y * w + x);
        [rgb[i], rgb[i + 1], rgb[i + 2]]
    };
    let focal = 120.0 / (20.0f64.to_radians()).tan();
    let radius = focal * 0.1 / (1.0f64 - 0.01).sqrt();
    // Inside the disc: red dominates (body 0's hue is 0). Outside: the grey-blue background.
    for (dx, dy) in [(0.0, 0.0), (0.6, 0.0), (-0.6, 0.3), (0.0, -0.6)] {
        let p = px(
            (160.0 + dx * radius) as usize,
            (120.0 + dy * radius) as usize,
        );
        assert!(
            p[0] > p[1] + 40 && p[0] > p[2] + 40,
            "inside at ({dx},{dy}): {p:?}"
        );
    }
    for (dx, dy) in [(1.15, 0.0), (-1.15, 0.0), (0.0, -1.15)] {
        let p = px(
            (160.0 + dx * radius) as usize,
            (120.0 + dy * radius) as usize,
        );
        assert!(p[2] >= p[0], "outside at ({dx},{dy}): {p:?}");
    }
    // The lit side (the light is up and to the left) is brighter than the far side.
    let lit = px(160 - (0.4 * radius) as usize, 120 - (0.4 * radius) as usize);
    let dark = px(160 + (0.6 * radius) as usize, 120 + (0.6 * radius) as usize);
    assert!(lit[0] > dark[0] + 40, "{lit:?} vs {dark:?}");
}

#[test]
fn render_frame_draws_a_world_as_the_png_path_draws_its_frame() {
    // One frame with a given camera: `render_bytes` (run, snapshot, draw, PNG) and
    // `render_frame` on a world built from the same scene must give the same pixels, with the
    // camera given and with the camera fitted to that frame.
    let scene = Scene::load(&repo("scenes/bounce.toml")).unwrap();
    let world = vsim_sim_runner::World::new(&scene).unwrap();
    for camera in [Some(Camera::parse("0,1.1,1:0,1.1,0").unwrap()), None] {
        let options = RenderOptions {
            frames: Some(1),
            every: Some(1),
            width: 96,
            height: 64,
            camera,
        };
        let (bytes, summary) = render_bytes(&scene, &options, Format::Png).unwrap();
        let (_, _, rgb) = decode_png(&bytes);
        let (frame, used) = render_frame(&world, camera, 96, 64).unwrap();
        assert_eq!(used, summary.camera);
        assert!(
            frame == rgb,
            "render_frame differs from the PNG ({camera:?})"
        );
    }
    let err = render_frame(&world, None, 8, 64).unwrap_err();
    assert!(err.to_string().contains("16..=4096"), "{err}");
}

#[test]
fn a_gif_holds_every_frame_at_the_scene_clock() {
    let scene = Scene::load(&repo("scenes/bounce.toml")).unwrap();
    let options = RenderOptions {
        frames: Some(9),
        every: Some(3),
        width: 96,
        height: 64,
        camera: None,
    };
    let (bytes, summary) = render_bytes(&scene, &options, Format::Gif).unwrap();
    assert_eq!((summary.frames, summary.steps), (9, 24));
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::Indexed);
    let mut dec = opts.read_info(std::io::Cursor::new(&bytes)).unwrap();
    assert_eq!((dec.width(), dec.height()), (96, 64));
    let mut n = 0;
    while let Some(f) = dec.read_next_frame().unwrap() {
        // 3 steps of 1/60 s = 5 hundredths of a second.
        assert_eq!(f.delay, 5);
        n += 1;
    }
    assert_eq!(n, 9);
}

#[test]
fn default_frames_end_on_the_scenes_last_step() {
    let scene = Scene::load(&repo("scenes/bounce.toml")).unwrap();
    // An interval that does not divide the run: the last frame still lands on its last step.
    let every = 7;
    assert_ne!(
        scene.steps % every,
        0,
        "pick an `every` that leaves a remainder"
    );
    let options = RenderOptions {
        frames: None,
        every: Some(every),
        width: 96,
        height: 64,
        camera: None,
    };
    let (_, png) = render_bytes(&scene, &options, Format::Png).unwrap();
    assert_eq!(png.steps, scene.steps.min(149 * every));
    let (_, gif) = render_bytes(&scene, &options, Format::Gif).unwrap();
    assert_eq!(gif.frames, (1 + scene.steps.div_ceil(every)).min(150));
    assert_eq!(gif.steps, png.steps);
}

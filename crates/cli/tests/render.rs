//! `vsim render` on the command line: bad options are refused with a message and exit code 2,
//! good ones write the picture asked for.

use std::path::{Path, PathBuf};
use std::process::Command;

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
fn bad_options_are_refused_with_a_message_and_exit_2() {
    let scene = repo("scenes/bounce.toml");
    let cases: [(&[&str], &str); 5] = [
        (&["--out", "x.jpg"], ".png or .gif"),
        (&["--out", "x.png", "--size", "10x10"], "--size"),
        (&["--out", "x.png", "--camera", "1,2:3"], "--camera"),
        (&["--out", "x.png", "--every", "0"], "--every"),
        (&["--out", "x.gif", "--frames", "999999"], "--frames"),
    ];
    for (args, needle) in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_vsim"))
            .arg("render")
            .arg(&scene)
            .args(args)
            .current_dir(scratch(""))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    let out = scratch("cli.png");
    let status = Command::new(env!("CARGO_BIN_EXE_vsim"))
        .args(["render"])
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .args(["--frames", "3", "--size", "64x48"])
        .status()
        .unwrap();
    assert!(status.success());
    let (w, h, _) = decode_png(&std::fs::read(&out).unwrap());
    assert_eq!((w, h), (64, 48));
}

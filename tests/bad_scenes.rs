//! The malformed-scene corpus (`tests/bad_scenes/*.toml`): every file is refused with one
//! message naming the file, line, column and field, never a panic. `expected.tsv` gives, per
//! file, the position of the offending token, the field path and a phrase of the message.

use std::path::Path;
use vsim::runner::Scene;

#[test]
fn every_malformed_scene_is_refused_at_its_position_and_field() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_scenes");
    let table = std::fs::read_to_string(dir.join("expected.tsv")).expect("expected.tsv");
    let mut checked = 0;
    let mut failures = Vec::new();
    for line in table
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let cols: Vec<&str> = line.split('\t').collect();
        let [name, pos, field, phrase] = cols[..] else {
            panic!("bad row {line:?}")
        };
        let path = dir.join(format!("{name}.toml"));
        let err = match std::panic::catch_unwind(|| Scene::load(&path)) {
            Ok(Ok(_)) => panic!("{name}: accepted"),
            Ok(Err(e)) => e.to_string(),
            Err(_) => panic!("{name}: panicked"),
        };
        let head = format!("{}:{pos}: field `{field}`: ", path.display());
        if !err.starts_with(&head) || !err.contains(phrase) || err.lines().count() != 1 {
            failures.push(format!("{name}: expected `{head}…{phrase}…`, got `{err}`"));
        }
        checked += 1;
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    let files = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "toml")
        })
        .count();
    assert_eq!(checked, files, "every corpus file has an expectation");
    assert!(checked >= 40, "the corpus holds {checked} scenes");
}

//! A scene given as a Python dict: converted to TOML text, which the runner then parses and
//! validates as it would a file (so every check and every message is the file's).
//!
//! `dict` → table, `list`/`tuple` → array, `bool`, `int`, `float`, `str` as themselves; anything
//! else (or a non-string key, or `None`, which TOML cannot hold) is a `TypeError` naming the
//! key's path. The text is written by `toml`'s serializer: a float keeps its exact value (Rust's
//! shortest round-trip form), so a dict and the file it was read from give bit-identical runs.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// `value` as a TOML value; `at` is its path for messages (`cloth.nu`, `ropes[0].start`).
fn to_value(value: &Bound<'_, PyAny>, at: &str) -> PyResult<toml::Value> {
    if value.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(value.extract()?));
    }
    if value.is_instance_of::<PyInt>() {
        let i: i64 = value.extract().map_err(|_| {
            PyTypeError::new_err(format!("{at}: integer out of the 64-bit range TOML holds"))
        })?;
        return Ok(toml::Value::Integer(i));
    }
    if value.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(value.extract()?));
    }
    if value.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(value.extract()?));
    }
    if let Ok(d) = value.cast::<PyDict>() {
        return Ok(toml::Value::Table(to_table(d, at)?));
    }
    let items: Option<Vec<Bound<'_, PyAny>>> = if let Ok(l) = value.cast::<PyList>() {
        Some(l.iter().collect())
    } else if let Ok(t) = value.cast::<PyTuple>() {
        Some(t.iter().collect())
    } else {
        None
    };
    match items {
        Some(items) => items
            .iter()
            .enumerate()
            .map(|(i, v)| to_value(v, &format!("{at}[{i}]")))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array),
        None => Err(PyTypeError::new_err(format!(
            "{at}: a scene value must be a dict, list, tuple, bool, int, float or str (got {})",
            value.get_type().name()?
        ))),
    }
}

/// `d` as a TOML table; `at` is its path (empty at the top).
fn to_table(d: &Bound<'_, PyDict>, at: &str) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let key: String = k.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "{}: scene keys must be strings",
                if at.is_empty() { "(document)" } else { at }
            ))
        })?;
        let path = if at.is_empty() {
            key.clone()
        } else {
            format!("{at}.{key}")
        };
        t.insert(key, to_value(&v, &path)?);
    }
    Ok(t)
}

/// The TOML text of a scene given as a dict (what `World.from_dict` parses).
///
/// Raises `TypeError` for a value TOML cannot hold.
#[pyfunction]
pub fn dict_to_toml(scene: &Bound<'_, PyDict>) -> PyResult<String> {
    let table = to_table(scene, "")?;
    toml::to_string(&table).map_err(|e| PyTypeError::new_err(format!("scene dict: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Embeds the interpreter (the crate links libpython outside maturin's builds): a dict
    /// becomes the TOML the runner parses, floats exact, and a `None` is refused by its path.
    #[test]
    fn a_dict_becomes_the_scene_text_with_exact_floats() {
        Python::initialize();
        Python::attach(|py| {
            let d = PyDict::new(py);
            let world = PyDict::new(py);
            world.set_item("dt", 0.1 + 0.2).unwrap();
            world.set_item("steps", 3).unwrap();
            d.set_item("world", world).unwrap();
            let text = dict_to_toml(&d).unwrap();
            let t: toml::Table = text.parse().unwrap();
            assert_eq!(t["world"]["dt"].as_float(), Some(0.1 + 0.2));
            assert_eq!(t["world"]["steps"].as_integer(), Some(3));
            d.set_item("cloth", PyDict::new(py)).unwrap();
            d.get_item("cloth")
                .unwrap()
                .unwrap()
                .set_item("mass", py.None())
                .unwrap();
            let e = dict_to_toml(&d).unwrap_err();
            assert!(e.to_string().contains("cloth.mass"), "{e}");
        });
    }
}

//! Where in a scene file a field stands: byte offsets to line and column, field paths to spans
//! and back, from toml's span-preserving parse.

use std::ops::Range;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// A 1-based line and column (columns count characters, not bytes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LineCol {
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub col: usize,
}

/// The line and column of byte `offset` in `src` (clamped to the end of the text).
#[must_use]
pub fn line_col(src: &str, offset: usize) -> LineCol {
    let mut offset = offset.min(src.len());
    while !src.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &src[..offset];
    let line = before.bytes().filter(|&b| b == b'\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let col = src[line_start..offset].chars().count() + 1;
    LineCol { line, col }
}

/// One step of a field path: a table key or an array index.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Segment {
    /// A table key.
    Key(String),
    /// An array index.
    Index(usize),
}

/// Formats a path as `particles.spheres[3].mass`.
#[must_use]
pub fn format_path(path: &[Segment]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Segment::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Segment::Index(i) => {
                s.push('[');
                s.push_str(&i.to_string());
                s.push(']');
            }
        }
    }
    s
}

/// Parses `particles.spheres[3].mass` into segments (the inverse of [`format_path`]).
#[must_use]
pub fn parse_path(path: &str) -> Vec<Segment> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if !key.is_empty() {
            out.push(Segment::Key(key.to_string()));
        }
        while let Some(end) = rest.find(']') {
            if let Ok(i) = rest[1..end].parse() {
                out.push(Segment::Index(i));
            }
            rest = &rest[end + 1..];
        }
    }
    out
}

/// A parsed document that answers span questions.
pub struct Document<'a> {
    root: Spanned<DeTable<'a>>,
    src: &'a str,
}

impl<'a> Document<'a> {
    /// Parses `src`, recovering what it can around syntax errors (so a duplicate key can still
    /// be named by its path).
    #[must_use]
    pub fn parse(src: &'a str) -> Self {
        Self {
            root: DeTable::parse_recoverable(src).0,
            src,
        }
    }

    /// The path of the field an error spanning `span` is about: empty when the span is the
    /// whole document (a field missing at the top level).
    #[must_use]
    pub fn path_of_span(&self, span: Range<usize>) -> Vec<Segment> {
        if span.start == 0 && span.end == 0 {
            return Vec::new();
        }
        self.path_at(span.start)
    }

    /// The span of the value at `path`, or of the deepest existing ancestor when the path is
    /// only partly present (a missing field is reported at the table that should hold it).
    #[must_use]
    pub fn span_of(&self, path: &[Segment]) -> Range<usize> {
        let mut span = self.root.span();
        let mut table: Option<&DeTable<'_>> = Some(self.root.get_ref());
        let mut array: Option<&[Spanned<DeValue<'_>>]> = None;
        for seg in path {
            let next: Option<&Spanned<DeValue<'_>>> = match (seg, table, array) {
                (Segment::Key(k), Some(t), _) => t
                    .iter()
                    .find(|(key, _)| key.get_ref().as_ref() == k.as_str())
                    .map(|(key, v)| {
                        // Prefer the key's span for tables (headers), the value's for scalars.
                        if matches!(v.get_ref(), DeValue::Table(_)) {
                            span = key.span();
                        }
                        v
                    }),
                (Segment::Index(i), _, Some(a)) => a.get(*i),
                _ => None,
            };
            let Some(v) = next else { break };
            if !matches!(v.get_ref(), DeValue::Table(_)) || v.span().start > 0 {
                span = v.span();
            }
            table = None;
            array = None;
            match v.get_ref() {
                DeValue::Table(t) => table = Some(t),
                DeValue::Array(a) => array = Some(a),
                _ => {}
            }
        }
        span
    }

    /// The path of the innermost key or value whose span holds byte `offset`.
    ///
    /// A key the parse could not keep (a duplicate) is named by the nearest table header before
    /// it and the key text at `offset`.
    #[must_use]
    pub fn path_at(&self, offset: usize) -> Vec<Segment> {
        let mut path = Vec::new();
        if descend_table(self.root.get_ref(), offset, &mut path) {
            return path;
        }
        let mut best = (0, Vec::new());
        last_header_before(self.root.get_ref(), offset, &mut Vec::new(), &mut best);
        let mut path = best.1;
        let ident = |s: &str| -> String {
            s.chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == '-')
                .collect()
        };
        let mut key = ident(self.src.get(offset..).unwrap_or(""));
        if key.is_empty() {
            // A value missing after `key =`: name the key at the start of the line.
            let line_start = self
                .src
                .get(..offset)
                .and_then(|s| s.rfind('\n'))
                .map_or(0, |i| i + 1);
            let line = self.src.get(line_start..offset).unwrap_or("").trim_start();
            if line.contains('=') {
                key = ident(line);
            }
        }
        if !key.is_empty() {
            path.push(Segment::Key(key));
        }
        path
    }
}

fn descend_table(t: &DeTable<'_>, offset: usize, path: &mut Vec<Segment>) -> bool {
    for (key, v) in t {
        let in_key = key.span().contains(&offset);
        let in_val =
            v.span().contains(&offset) || (v.span().end == offset && offset > v.span().start);
        if in_key || in_val {
            path.push(Segment::Key(key.get_ref().to_string()));
            if in_val {
                descend_value(v.get_ref(), offset, path);
            }
            return true;
        }
        // A table opened by a header spans only its header; look inside anyway.
        if let DeValue::Table(inner) = v.get_ref() {
            let mark = path.len();
            path.push(Segment::Key(key.get_ref().to_string()));
            if descend_table(inner, offset, path) {
                return true;
            }
            path.truncate(mark);
        }
        if let DeValue::Array(items) = v.get_ref() {
            let mark = path.len();
            path.push(Segment::Key(key.get_ref().to_string()));
            for (i, item) in items.iter().enumerate() {
                if let DeValue::Table(inner) = item.get_ref() {
                    path.push(Segment::Index(i));
                    if item.span().contains(&offset) || descend_table(inner, offset, path) {
                        return true;
                    }
                    path.pop();
                }
            }
            path.truncate(mark);
        }
    }
    false
}

/// The path of the table whose header starts last before `offset`.
fn last_header_before(
    t: &DeTable<'_>,
    offset: usize,
    path: &mut Vec<Segment>,
    best: &mut (usize, Vec<Segment>),
) {
    for (key, v) in t {
        path.push(Segment::Key(key.get_ref().to_string()));
        match v.get_ref() {
            DeValue::Table(inner) => {
                let start = key.span().start;
                if start < offset && start >= best.0 {
                    *best = (start, path.clone());
                }
                last_header_before(inner, offset, path, best);
            }
            DeValue::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    if let DeValue::Table(inner) = item.get_ref() {
                        path.push(Segment::Index(i));
                        let start = item.span().start;
                        if start < offset && start >= best.0 {
                            *best = (start, path.clone());
                        }
                        last_header_before(inner, offset, path, best);
                        path.pop();
                    }
                }
            }
            _ => {}
        }
        path.pop();
    }
}

fn descend_value(v: &DeValue<'_>, offset: usize, path: &mut Vec<Segment>) {
    match v {
        DeValue::Table(t) => {
            descend_table(t, offset, path);
        }
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                if item.span().contains(&offset) {
                    path.push(Segment::Index(i));
                    descend_value(item.get_ref(), offset, path);
                    return;
                }
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRC: &str = "[world]\ndt = 0.01\n\n[[particles.spheres]]\nmass = 1.0\nradius = 0.5\n\n[[particles.spheres]]\nmass = -2.0\nposition = [1.0, 2.0, 3.0]\n";

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("ab\ncd", 0), LineCol { line: 1, col: 1 });
        assert_eq!(line_col("ab\ncd", 4), LineCol { line: 2, col: 2 });
        assert_eq!(line_col("é\nx", 3), LineCol { line: 2, col: 1 });
    }

    #[test]
    fn path_round_trip() {
        let p = parse_path("particles.spheres[1].position[2]");
        assert_eq!(format_path(&p), "particles.spheres[1].position[2]");
    }

    #[test]
    fn span_of_finds_array_of_tables_fields() {
        let doc = Document::parse(SRC);
        let span = doc.span_of(&parse_path("particles.spheres[1].mass"));
        assert_eq!(&SRC[span.clone()], "-2.0");
        assert_eq!(line_col(SRC, span.start), LineCol { line: 9, col: 8 });
        let span = doc.span_of(&parse_path("particles.spheres[1].position[2]"));
        assert_eq!(&SRC[span], "3.0");
        let span = doc.span_of(&parse_path("world.dt"));
        assert_eq!(&SRC[span], "0.01");
    }

    #[test]
    fn path_at_inverts_span_of() {
        let doc = Document::parse(SRC);
        for p in [
            "world.dt",
            "particles.spheres[0].radius",
            "particles.spheres[1].mass",
            "particles.spheres[1].position[1]",
        ] {
            let span = doc.span_of(&parse_path(p));
            assert_eq!(format_path(&doc.path_at(span.start)), p, "{p}");
        }
    }
}

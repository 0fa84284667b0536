//! A minimal reader for the comma-separated files the scenarios and benchmarks write (a header
//! line, no quoting: no field of theirs holds a comma).

use std::path::Path;

/// A CSV table: header names and rows of fields.
#[derive(Clone, Debug, Default)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, each as many fields as it had (short rows are allowed).
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Parses CSV text.
    pub fn parse(text: &str) -> Self {
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header = lines
            .next()
            .map(|l| l.split(',').map(|s| s.trim().to_string()).collect())
            .unwrap_or_default();
        let rows = lines
            .map(|l| l.split(',').map(|s| s.trim().to_string()).collect())
            .collect();
        Self { header, rows }
    }

    /// Reads and parses `path`; `None` when it cannot be read.
    pub fn read(path: &Path) -> Option<Self> {
        std::fs::read_to_string(path).ok().map(|t| Self::parse(&t))
    }

    /// Index of column `name`.
    pub fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// Field `name` of `row` as text ("" when absent).
    pub fn s<'a>(&self, row: &'a [String], name: &str) -> &'a str {
        self.col(name)
            .and_then(|i| row.get(i))
            .map_or("", String::as_str)
    }

    /// Field `name` of `row` as a number (`None` when absent or not a number; `inf` and `NaN`
    /// parse).
    pub fn f(&self, row: &[String], name: &str) -> Option<f64> {
        self.s(row, name).parse().ok()
    }

    /// Distinct values of column `name`, in first-seen order.
    pub fn distinct(&self, name: &str) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        for r in &self.rows {
            let s = self.s(r, name);
            if !s.is_empty() && !v.iter().any(|x| x == s) {
                v.push(s.to_string());
            }
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_header_numbers_and_short_rows() {
        let t = Table::parse("a,b,c\n1,x,inf\n2.5\n\n");
        assert_eq!(t.header, ["a", "b", "c"]);
        assert_eq!(t.rows.len(), 2);
        assert_eq!(t.f(&t.rows[0], "a"), Some(1.0));
        assert_eq!(t.f(&t.rows[0], "c"), Some(f64::INFINITY));
        assert_eq!(t.f(&t.rows[0], "b"), None);
        assert_eq!(t.f(&t.rows[1], "c"), None);
        assert_eq!(t.distinct("b"), ["x"]);
    }
}

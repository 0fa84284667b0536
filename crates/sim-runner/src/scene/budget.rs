//! The scene-wide memory budget: what a scene will need, estimated from its counts before
//! anything is allocated, against a limit (by default the machine's available memory).
//!
//! The estimate is `max(parse, world)`: parsing holds the TOML's syntax tree (about
//! [`PARSE_BYTES_PER_BYTE`] bytes per byte of scene text, freed before the world is built);
//! the world holds, per item, the bytes below plus [`FIXED_BYTES`]:
//!
//! | item | bytes | measured (peak, counting allocator) |
//! |---|---|---|
//! | particle-system sphere | 8 000 | 6 010 (5 000-sphere pit, 30 steps) and 7 780 (`pit_300`, 60 steps) with every buffer reserved at the build (the resting pass's solver and kernel for `8 n` rows plus a row per sphere and wall, the octree's worst-case entries); before: 2 300–2 700 (pits of 2 000–32 000, 5 steps); 3 530 (5 000-sphere pit, 30 steps) and 4 060 (`pit_300`, 60 steps) with the frame-coherent broad phase; 4 100 and 4 960 (the same two) with the resting pass on the contact solver's SoA rows and solver bodies |
//! | rigid sphere where a non-chain island may be solved directly | 10 000 + 10 200 | 18 140 (`heavy_on_pile`: 1 000 spheres under a 1000× one, one island of about 2 450 rows, 60 steps; the factor is made in the first steps) |
//! | rigid sphere | 10 000 | 8 560 (5 000, rotation) and 8 420 (`rigid_pit_10k`), 30 and 60 steps, with the contact solver, its islands and the kernel's row blocks reserved at the build for `9 n + 64` rows; before: 3 380–3 480 (pits of 1 000–32 000, with and without rotation); 4 600 (`rigid_pit_10k`) and 4 570 (5 000, rotation) with the contact solver's SoA rows and islands; 5 540 (`rigid_pit_10k`) with the coloured contact kernel's row blocks and solver bodies |
//! | cloth particle, explicit or symplectic Euler | 800 | 618–624 (grids of 50² to 200², bend springs on) |
//! | cloth particle, implicit Euler | 1 600 | 1 204–1 221 (same grids) |
//! | rope particle | 1 250 | 920 (Gauss–Seidel) – 989 (direct), ropes of 10³–10⁵ |
//! | `[springs]` particle, and link | 160 each | 224 per particle + link (chains of 1 000 and 4 000) |
//! | particle in a `[[collide]]` entry | 1 500 | 1 210 (`ball_into_cloth`, 21², with the pass's solver and kernel reserved at the build for 4 rows a particle); before: 880–914 (`ball_into_cloth` at 21² and 51², triangles on); 693–731 with `surface = false` |
//!
//! The per-item figures are those measurements rounded up by about 25 % (they are fitted, on
//! the sizes named; `tests/memory_estimate.rs` checks the estimate against the measured peak on
//! other sizes and on the shipped scenes). A step allocates nothing (each system reserves its buffers
//! from the scene's size when it is built; a directly solved island's new contact pattern is
//! the stated exception), so the peak is reached when the world is built.
//!
//! The estimate is of heap allocated, which bounds the resident set from above: reserved but
//! untouched capacity is not resident. Peak RSS of `vsim run --steps 5` (release build, loaded
//! 2-core machine), against the estimate: 3 ropes of 10^6, 1.68 GiB for 3.49 GiB (2.1×);
//! a 300×300 implicit cloth, 83 MiB for 138 MiB (1.7×); `rigid_pit_10k`, 14 MiB for 48 MiB
//! (3.5×); a 200 000-sphere particle pit, 104 MiB for 763 MiB (7.4×: the particle system
//! reserves far more than it touches). A limit set from the available memory is therefore
//! conservative; `--memory-limit` raises it.

use super::validate::Invalid;
use std::fmt;

/// Bytes of parser state per byte of scene text (measured 49–64, rounded up).
pub const PARSE_BYTES_PER_BYTE: u64 = 70;
/// Bytes every world holds whatever its size (measured: 1–60 KiB for the small shipped scenes,
/// about 0.9 MiB of octree for a 2 000-sphere pit, which the per-sphere figures cover).
pub const FIXED_BYTES: u64 = 512 << 10;
/// Per particle-system sphere.
pub const PARTICLE_BYTES: u64 = 8_000;
/// Per rigid sphere (raised from 7 000 when the substep's impact buffers and the kernel's
/// per-row buffers brought a 5 000-sphere rotating pit to 7 100 measured, and from 8 000 when
/// the contact solver's buffers were reserved at the build: 8 560 measured; the
/// `rigid_pit_10k` RSS ratio above was taken at 7 000).
pub const RIGID_BYTES: u64 = 10_000;
/// Per rigid sphere again where a non-chain island may be factored (`solver = "direct"`, or
/// `auto` with a mass ratio that makes Gauss–Seidel fall short): the island's sparse `L D Lᵀ`
/// and its analysis. Measured 8 140 per sphere on `heavy_on_pile` (1 000 spheres and a 1000×
/// one in one island of about 2 450 rows, 60 steps), rounded up by about 25 %. Fitted on that
/// size: a factor's fill grows faster than its rows, so a larger island factored directly
/// needs more per sphere.
pub const RIGID_DIRECT_BYTES: u64 = 10_200;
/// Per cloth particle with an explicit integrator.
pub const CLOTH_EXPLICIT_BYTES: u64 = 800;
/// Per cloth particle with implicit Euler (the sparse matrix and the CG vectors).
pub const CLOTH_IMPLICIT_BYTES: u64 = 1_600;
/// Per rope particle.
pub const ROPE_BYTES: u64 = 1_250;
/// Per cloth or rope particle of a `[[collide]]` entry (the contact pass's bodies, rows,
/// start state and surface features).
pub const COLLIDE_BYTES: u64 = 1_500;
/// Per `[springs]` particle and per link.
pub const SPRING_ITEM_BYTES: u64 = 160;

/// The limit a scene's estimate is held to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MemoryLimit {
    /// Bytes.
    pub bytes: u64,
    /// Where the figure comes from (`available memory`, `--memory-limit`), for messages.
    pub source: &'static str,
}

impl MemoryLimit {
    /// The machine's available memory (`MemAvailable` of `/proc/meminfo`), or no limit where
    /// that cannot be read.
    #[must_use]
    pub fn available() -> Self {
        let bytes = std::fs::read_to_string("/proc/meminfo")
            .ok()
            .and_then(|text| {
                text.lines()
                    .find_map(|l| l.strip_prefix("MemAvailable:"))
                    .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            })
            .map_or(u64::MAX, |kb| kb.saturating_mul(1024));
        Self {
            bytes,
            source: "the available memory",
        }
    }

    /// A limit given on the command line.
    #[must_use]
    pub fn given(bytes: u64) -> Self {
        Self {
            bytes,
            source: "--memory-limit",
        }
    }

    /// Parses `8G`, `512M`, `1.5GiB`, `100000` (bytes); binary units (`K` = 1024).
    ///
    /// # Errors
    /// A message when the text is not a size.
    pub fn parse(text: &str) -> Result<u64, String> {
        let t = text.trim();
        let split = t
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(t.len());
        let (num, unit) = t.split_at(split);
        let x: f64 = num
            .parse()
            .map_err(|_| format!("`{text}` is not a size (examples: 8G, 512M, 100000)"))?;
        let scale = match unit.trim().to_ascii_lowercase().as_str() {
            "" | "b" => 1u64,
            "k" | "kb" | "kib" => 1 << 10,
            "m" | "mb" | "mib" => 1 << 20,
            "g" | "gb" | "gib" => 1 << 30,
            "t" | "tb" | "tib" => 1 << 40,
            other => {
                return Err(format!(
                    "unknown unit `{other}` in `{text}` (use K, M, G or T)"
                ));
            }
        };
        let bytes = x * scale as f64;
        if !(bytes.is_finite() && bytes >= 1.0) {
            return Err(format!("`{text}` is not a positive size"));
        }
        Ok(bytes.min(u64::MAX as f64) as u64)
    }
}

/// What a scene is estimated to need.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct MemoryEstimate {
    /// Peak while parsing, bytes.
    pub parse: u64,
    /// Each system's share of the world: (the count field that drives it, bytes).
    pub parts: Vec<(String, u64)>,
}

impl MemoryEstimate {
    /// The world's bytes: [`FIXED_BYTES`] plus every part.
    #[must_use]
    pub fn world(&self) -> u64 {
        self.parts
            .iter()
            .fold(FIXED_BYTES, |a, (_, b)| a.saturating_add(*b))
    }

    /// The estimated peak, `max(parse, world)`, bytes.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.parse.max(self.world())
    }

    /// Adds `count` items of `bytes_each`, driven by the count field `field`.
    pub fn add(&mut self, field: impl Into<String>, count: u64, bytes_each: u64) {
        self.parts
            .push((field.into(), count.saturating_mul(bytes_each)));
    }

    /// Refuses the scene when the estimate exceeds `limit`, at the count field of the largest
    /// part (or the file, when parsing is the peak).
    ///
    /// # Errors
    /// The refusal, with the estimate, its parts and the limit.
    pub fn check(&self, limit: MemoryLimit) -> Result<(), Invalid> {
        let total = self.total();
        if total <= limit.bytes {
            return Ok(());
        }
        // The first of the largest parts (`rev`: `max_by_key` keeps the last of equals).
        let largest = self.parts.iter().rev().max_by_key(|(_, b)| *b);
        let field = match largest {
            Some((f, b)) if *b >= self.parse => f.clone(),
            _ => "(file)".into(),
        };
        Err(Invalid {
            field,
            message: format!(
                "the scene needs about {} ({self}); the limit is {} ({}); raise it with --memory-limit",
                bytes(total),
                bytes(limit.bytes),
                limit.source
            ),
        })
    }
}

impl fmt::Display for MemoryEstimate {
    /// `parse 1.2 MiB, world 3.4 GiB: particles 3.3 GiB, ...`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "parse {}, world {}",
            bytes(self.parse),
            bytes(self.world())
        )?;
        let mut parts: Vec<_> = self.parts.iter().filter(|(_, b)| *b > 0).collect();
        parts.sort_by_key(|(_, b)| std::cmp::Reverse(*b));
        for (i, (field, b)) in parts.iter().take(4).enumerate() {
            write!(
                f,
                "{} {field} {}",
                if i == 0 { ":" } else { "," },
                bytes(*b)
            )?;
        }
        if parts.len() > 4 {
            write!(f, ", …")?;
        }
        Ok(())
    }
}

/// Bytes in binary units, three decimals.
#[must_use]
pub fn bytes(b: u64) -> String {
    if b == u64::MAX {
        return "unlimited".into();
    }
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut x = b as f64;
    let mut u = 0;
    while x >= 1024.0 && u + 1 < units.len() {
        x /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} B")
    } else {
        format!("{x:.3} {}", units[u])
    }
}

//! Threads (feature `parallel`): the force pass and the explicit integrators on rayon, with
//! results bit-identical to the serial loop at any thread count.
//!
//! The serial force pass adds each spring's force to its two ends in spring order: particle
//! `i` ends with `f_i = (m_i g - c v_i) + s_1 f_{s_1} + s_2 f_{s_2} + ...` over the springs
//! `s_1 < s_2 < ...` that touch it (sign `+` at end `a`, `-` at end `b`). The parallel pass
//! cuts the particles into fixed ranges of [`CHUNK`] (independent of the thread count); each
//! range owns the list, ascending, of the springs with an end in it, and one task per range
//! starts its particles from `m g - c v` and runs through its list, adding each spring's force
//! to the ends that lie in the range. So every particle receives the same terms in the same
//! order as in the serial loop, whichever thread runs it, and the bits do not depend on the
//! number of threads (tested at 1, 2, 4 and 8). A spring between two ranges is computed by
//! both (the same operations, so the same value). The largest strain is a maximum (exact in
//! any order, NaN kept).
//!
//! Cost over the serial loop: the springs that cross a range boundary are computed twice (for
//! a row-major grid with ranges of whole rows, about one in `CHUNK / width` springs) and the
//! springs are reached through an index list.

use crate::SpringSystem;
use rayon::prelude::*;
use vsim_math::Real;

/// Particles per task; fixed, so the split never depends on the thread count.
const CHUNK: usize = 2048;

/// Buffers of the parallel pass, built once by [`SpringSystem::set_parallel`].
#[derive(Clone, Debug, Default)]
pub(crate) struct ParallelBuffers {
    /// The springs with an end in range `k` (particles `k * CHUNK..`), ascending:
    /// `springs[offsets[k]..offsets[k + 1]]`.
    offsets: Vec<u32>,
    springs: Vec<u32>,
    /// Largest strain per range.
    chunk_worst: Vec<Real>,
}

impl ParallelBuffers {
    /// Builds the per-range spring lists of `ends` over `n` particles.
    pub(crate) fn new(n: usize, ends: &[[u32; 2]]) -> Self {
        let ranges = n.div_ceil(CHUNK);
        let mut offsets = vec![0u32; ranges + 1];
        let range_of = |p: u32| p as usize / CHUNK;
        for &[a, b] in ends {
            offsets[range_of(a) + 1] += 1;
            if range_of(b) != range_of(a) {
                offsets[range_of(b) + 1] += 1;
            }
        }
        for k in 0..ranges {
            offsets[k + 1] += offsets[k];
        }
        let mut cursor: Vec<u32> = offsets[..ranges].to_vec();
        let mut springs = vec![0u32; offsets[ranges] as usize];
        for (s, &[a, b]) in ends.iter().enumerate() {
            let (ka, kb) = (range_of(a), range_of(b));
            springs[cursor[ka] as usize] = s as u32;
            cursor[ka] += 1;
            if kb != ka {
                springs[cursor[kb] as usize] = s as u32;
                cursor[kb] += 1;
            }
        }
        Self {
            offsets,
            springs,
            chunk_worst: vec![0.0; ranges],
        }
    }
}

/// `max` that keeps a NaN (a NaN strain is never hidden).
#[inline]
fn worst_of(w: Real, x: Real) -> Real {
    if w.is_nan() || x.is_nan() {
        Real::NAN
    } else {
        w.max(x)
    }
}

/// The parallel force pass: fills `sys.force` bit-identically to
/// [`SpringSystem::accumulate_forces`] and returns the largest strain.
pub(crate) fn accumulate_forces(sys: &mut SpringSystem) -> Real {
    let g = sys.config.gravity;
    let c = sys.config.damping;
    let SpringSystem {
        pos,
        vel,
        mass,
        force,
        ends,
        rest,
        inv_rest,
        stiff,
        sdamp,
        par,
        ..
    } = sys;
    let par = par.as_mut().expect("set_parallel built the buffers");
    let ParallelBuffers {
        offsets,
        springs,
        chunk_worst,
    } = par;
    let (pos, vel) = (&*pos, &*vel);
    force
        .par_chunks_mut(CHUNK)
        .zip(chunk_worst.par_iter_mut())
        .enumerate()
        .for_each(|(k, (out, w))| {
            let lo = k * CHUNK;
            let hi = lo + out.len();
            for (j, f) in out.iter_mut().enumerate() {
                let i = lo + j;
                *f = mass[i] * g - c * vel[i];
            }
            let mut worst: Real = 0.0;
            for &s in &springs[offsets[k] as usize..offsets[k + 1] as usize] {
                let s = s as usize;
                let [a, b] = ends[s];
                let (a, b) = (a as usize, b as usize);
                // The serial loop's operations, in its order (see `accumulate_forces`).
                let d = pos[a] - pos[b];
                let l = d.length();
                let l0 = rest[s];
                worst = worst_of(worst, (l - l0).abs() * inv_rest[s]);
                if l > 0.0 {
                    let inv_l = 1.0 / l;
                    let n = d * inv_l;
                    let mut f = (stiff[s] * (l0 - l)) * n;
                    let kd = sdamp[s];
                    if kd > 0.0 {
                        f -= kd * (vel[a] - vel[b]).dot(n) * n;
                    }
                    if (lo..hi).contains(&a) {
                        out[a - lo] += f;
                    }
                    if (lo..hi).contains(&b) {
                        out[b - lo] -= f;
                    }
                }
            }
            *w = worst;
        });
    chunk_worst.iter().fold(0.0, |w, &x| worst_of(w, x))
}

/// The symplectic Euler update on threads (per particle, so trivially the serial bits).
pub(crate) fn symplectic(sys: &mut SpringSystem, h: Real) {
    let (force, inv_mass) = (&sys.force, &sys.inv_mass);
    sys.pos
        .par_chunks_mut(CHUNK)
        .zip(sys.vel.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(k, (p, v))| {
            for j in 0..p.len() {
                let i = k * CHUNK + j;
                let w = inv_mass[i];
                if w > 0.0 {
                    v[j] += h * (force[i] * w);
                    p[j] += h * v[j];
                }
            }
        });
}

/// The explicit Euler update on threads.
pub(crate) fn explicit(sys: &mut SpringSystem, h: Real) {
    let (force, inv_mass) = (&sys.force, &sys.inv_mass);
    sys.pos
        .par_chunks_mut(CHUNK)
        .zip(sys.vel.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(k, (p, v))| {
            for j in 0..p.len() {
                let i = k * CHUNK + j;
                let w = inv_mass[i];
                if w > 0.0 {
                    let a = force[i] * w;
                    p[j] += h * v[j];
                    v[j] += h * a;
                }
            }
        });
}

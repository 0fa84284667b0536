//! Threads (feature `parallel`): the force pass and the explicit integrators on rayon, with
//! results bit-identical to the serial loop at any thread count.
//!
//! The serial force pass adds each spring's force to its two ends in spring order: particle
//! `i` ends with `f_i = (m_i g - c v_i) + s_1 f_{s_1} + s_2 f_{s_2} + ...` over the springs
//! `s_1 < s_2 < ...` that touch it (sign `+` at end `a`, `-` at end `b`, and `x - y` is
//! `x + (-y)` exactly in IEEE arithmetic). The parallel pass computes the same sum in two
//! phases: (1) each spring's force into a per-spring buffer, in fixed chunks of springs;
//! (2) each particle gathers its springs' forces from an incidence list sorted by spring
//! index, in fixed chunks of particles. Every output is produced by the same operations in the
//! same order as in the serial loop, whichever thread runs its chunk, so the bits do not depend
//! on the number of threads (tested at 1, 2, 4 and 8). The largest strain is a maximum (exact
//! in any order, NaN kept).
//!
//! Cost: the extra pass reads 24 bytes per spring end and writes 24 per spring; on one thread
//! that is slower than the serial loop, which is why the serial loop stays the default.

use crate::SpringSystem;
use rayon::prelude::*;
use vsim_math::{Real, Vec3};

/// Springs (phase 1) or particles (phase 2) per task; fixed, so the split never depends on
/// the thread count.
const CHUNK: usize = 2048;

/// Buffers of the parallel pass, built once by [`SpringSystem::set_parallel`].
#[derive(Clone, Debug, Default)]
pub(crate) struct ParallelBuffers {
    /// Incidence (CSR): the springs at particle `i` are
    /// `entries[offsets[i]..offsets[i + 1]]`, each `spring << 1 | (1 if i is its end b)`,
    /// ascending by spring.
    offsets: Vec<u32>,
    entries: Vec<u32>,
    /// Per-spring force on end `a`, and whether the spring acts (`l > 0`).
    spring_force: Vec<Vec3>,
    acts: Vec<bool>,
    /// Largest strain per chunk of springs.
    chunk_worst: Vec<Real>,
}

impl ParallelBuffers {
    /// Builds the incidence lists of `ends` over `n` particles.
    pub(crate) fn new(n: usize, ends: &[[u32; 2]]) -> Self {
        let mut offsets = vec![0u32; n + 1];
        for &[a, b] in ends {
            offsets[a as usize + 1] += 1;
            offsets[b as usize + 1] += 1;
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        let mut cursor: Vec<u32> = offsets[..n].to_vec();
        let mut entries = vec![0u32; 2 * ends.len()];
        for (s, &[a, b]) in ends.iter().enumerate() {
            let s = s as u32;
            entries[cursor[a as usize] as usize] = s << 1;
            cursor[a as usize] += 1;
            entries[cursor[b as usize] as usize] = (s << 1) | 1;
            cursor[b as usize] += 1;
        }
        Self {
            offsets,
            entries,
            spring_force: vec![Vec3::ZERO; ends.len()],
            acts: vec![false; ends.len()],
            chunk_worst: vec![0.0; ends.len().div_ceil(CHUNK)],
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
        entries,
        spring_force,
        acts,
        chunk_worst,
    } = par;
    let (pos, vel) = (&*pos, &*vel);
    spring_force
        .par_chunks_mut(CHUNK)
        .zip(acts.par_chunks_mut(CHUNK))
        .zip(chunk_worst.par_iter_mut())
        .enumerate()
        .for_each(|(k, ((fs, on), w))| {
            let base = k * CHUNK;
            let mut worst: Real = 0.0;
            for j in 0..fs.len() {
                let s = base + j;
                let [a, b] = ends[s];
                let (a, b) = (a as usize, b as usize);
                let d = pos[a] - pos[b];
                let l = d.length();
                let l0 = rest[s];
                worst = worst_of(worst, (l - l0).abs() * inv_rest[s]);
                on[j] = l > 0.0;
                if l > 0.0 {
                    // The serial loop's operations, in its order (see `accumulate_forces`).
                    let inv_l = 1.0 / l;
                    let n = d * inv_l;
                    let mut f = (stiff[s] * (l0 - l)) * n;
                    let kd = sdamp[s];
                    if kd > 0.0 {
                        f -= kd * (vel[a] - vel[b]).dot(n) * n;
                    }
                    fs[j] = f;
                }
            }
            *w = worst;
        });
    let (spring_force, acts) = (&*spring_force, &*acts);
    force
        .par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(k, out)| {
            let base = k * CHUNK;
            for (j, f_out) in out.iter_mut().enumerate() {
                let i = base + j;
                let mut f = mass[i] * g - c * vel[i];
                for &e in &entries[offsets[i] as usize..offsets[i + 1] as usize] {
                    let s = (e >> 1) as usize;
                    if acts[s] {
                        if e & 1 == 0 {
                            f += spring_force[s];
                        } else {
                            f -= spring_force[s];
                        }
                    }
                }
                *f_out = f;
            }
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

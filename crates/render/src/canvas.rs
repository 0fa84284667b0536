//! A software canvas: RGB in `f32`, drawn at twice the output resolution and box-filtered down,
//! so every edge is anti-aliased. Shapes are painted over each other in the order they come
//! (the painter's algorithm; the caller sorts by depth).
//!
//! Only `+ − × ÷` and `sqrt` touch pixels, all correctly rounded in IEEE 754, so the same
//! scene gives the same bytes.

/// Supersampling factor per axis.
pub const SUPERSAMPLE: usize = 2;

/// An RGB colour, components in `[0, 1]`.
pub type Rgb = [f32; 3];

/// A unit light direction and the shading constants of the Lambert model
/// `c = base · (ambient + diffuse · max(0, n·l)) + specular · max(0, n·h)^32`.
#[derive(Clone, Copy, Debug)]
pub struct Light {
    /// Direction towards the light, in camera coordinates (x right, y up, z away from the eye).
    pub dir: [f32; 3],
    /// Half vector between the light and the eye, in camera coordinates.
    pub half: [f32; 3],
}

/// Ambient term of the shading.
pub const AMBIENT: f32 = 0.28;
/// Diffuse term of the shading.
pub const DIFFUSE: f32 = 0.72;
/// Specular term of the shading.
pub const SPECULAR: f32 = 0.35;

/// The canvas: `width × height` supersampled pixels.
pub struct Canvas {
    width: usize,
    height: usize,
    pixels: Vec<Rgb>,
}

fn mix(dst: &mut Rgb, src: Rgb, alpha: f32) {
    for k in 0..3 {
        dst[k] += (src[k] - dst[k]) * alpha;
    }
}

fn pow32(x: f32) -> f32 {
    let mut y = x;
    for _ in 0..5 {
        y *= y;
    }
    y
}

impl Canvas {
    /// A canvas for an output image of `width × height`, filled with a vertical gradient from
    /// `top` to `bottom`.
    #[must_use]
    pub fn new(width: usize, height: usize, top: Rgb, bottom: Rgb) -> Self {
        let (w, h) = (width * SUPERSAMPLE, height * SUPERSAMPLE);
        let mut pixels = Vec::with_capacity(w * h);
        for y in 0..h {
            let t = y as f32 / (h.max(2) - 1) as f32;
            let mut c = top;
            mix(&mut c, bottom, t);
            pixels.extend(std::iter::repeat_n(c, w));
        }
        Self {
            width: w,
            height: h,
            pixels,
        }
    }

    /// The supersampled size.
    #[must_use]
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Pixel-box of a shape spanning `[x0, x1] × [y0, y1]`, clamped to the canvas; `None` when
    /// it is outside.
    fn clamp_box(
        &self,
        x0: f64,
        x1: f64,
        y0: f64,
        y1: f64,
    ) -> Option<(usize, usize, usize, usize)> {
        if !(x0.is_finite() && x1.is_finite() && y0.is_finite() && y1.is_finite()) {
            return None;
        }
        let (w, h) = (self.width as f64, self.height as f64);
        if x1 < 0.0 || y1 < 0.0 || x0 >= w || y0 >= h {
            return None;
        }
        let xa = x0.max(0.0).floor() as usize;
        let ya = y0.max(0.0).floor() as usize;
        let xb = (x1.ceil().min(w - 1.0)) as usize;
        let yb = (y1.ceil().min(h - 1.0)) as usize;
        Some((xa, xb, ya, yb))
    }

    /// A sphere seen as a disc at `(cx, cy)` of radius `r` (supersampled pixels), shaded per
    /// pixel with the normal `n = (dx, dy, −√(1 − dx² − dy²))` of the visible hemisphere.
    pub fn sphere(&mut self, cx: f64, cy: f64, r: f64, base: Rgb, light: &Light) {
        if r.is_nan() || r <= 0.0 {
            return;
        }
        let Some((xa, xb, ya, yb)) =
            self.clamp_box(cx - r - 1.0, cx + r + 1.0, cy - r - 1.0, cy + r + 1.0)
        else {
            return;
        };
        let (cx, cy, r) = (cx as f32, cy as f32, r as f32);
        let inv = 1.0 / r;
        for y in ya..=yb {
            let dy = (y as f32 + 0.5 - cy) * inv;
            for x in xa..=xb {
                let dx = (x as f32 + 0.5 - cx) * inv;
                let d2 = dx * dx + dy * dy;
                let d = d2.sqrt();
                let coverage = ((1.0 - d) * r + 0.5).clamp(0.0, 1.0);
                if coverage <= 0.0 {
                    continue;
                }
                let dc = d2.min(1.0);
                // Camera coordinates: x right, y up (screen y points down), z away from the eye.
                let n = [dx, -dy, -(1.0 - dc).sqrt()];
                let ndl =
                    (n[0] * light.dir[0] + n[1] * light.dir[1] + n[2] * light.dir[2]).max(0.0);
                let ndh =
                    (n[0] * light.half[0] + n[1] * light.half[1] + n[2] * light.half[2]).max(0.0);
                let rim = if d > 0.9 { 1.0 - (d - 0.9) * 2.5 } else { 1.0 };
                let s = (AMBIENT + DIFFUSE * ndl) * rim;
                let spec = SPECULAR * pow32(ndh);
                let c = [
                    (base[0] * s + spec).min(1.0),
                    (base[1] * s + spec).min(1.0),
                    (base[2] * s + spec).min(1.0),
                ];
                mix(&mut self.pixels[y * self.width + x], c, coverage);
            }
        }
    }

    /// A flat disc (a rope's particle, a marker).
    pub fn disc(&mut self, cx: f64, cy: f64, r: f64, color: Rgb) {
        let Some((xa, xb, ya, yb)) =
            self.clamp_box(cx - r - 1.0, cx + r + 1.0, cy - r - 1.0, cy + r + 1.0)
        else {
            return;
        };
        let (cx, cy, r) = (cx as f32, cy as f32, r as f32);
        for y in ya..=yb {
            let dy = y as f32 + 0.5 - cy;
            for x in xa..=xb {
                let dx = x as f32 + 0.5 - cx;
                let coverage = (r - (dx * dx + dy * dy).sqrt() + 0.5).clamp(0.0, 1.0);
                if coverage > 0.0 {
                    mix(&mut self.pixels[y * self.width + x], color, coverage);
                }
            }
        }
    }

    /// A line from `a` to `b` of `width` pixels with round caps, blended with `alpha`.
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), width: f64, color: Rgb, alpha: f32) {
        let hw = width / 2.0;
        let Some((xa, xb, ya, yb)) = self.clamp_box(
            a.0.min(b.0) - hw - 1.0,
            a.0.max(b.0) + hw + 1.0,
            a.1.min(b.1) - hw - 1.0,
            a.1.max(b.1) + hw + 1.0,
        ) else {
            return;
        };
        // Guard against lines that reach far outside the image (a point near the eye).
        if (xb - xa) * (yb - ya) > 64 * self.width * self.height {
            return;
        }
        let (ax, ay, bx, by, hw) = (a.0 as f32, a.1 as f32, b.0 as f32, b.1 as f32, hw as f32);
        let (ex, ey) = (bx - ax, by - ay);
        let len2 = ex * ex + ey * ey;
        for y in ya..=yb {
            let py = y as f32 + 0.5;
            for x in xa..=xb {
                let px = x as f32 + 0.5;
                let t = if len2 > 0.0 {
                    (((px - ax) * ex + (py - ay) * ey) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (qx, qy) = (px - (ax + t * ex), py - (ay + t * ey));
                let coverage = (hw - (qx * qx + qy * qy).sqrt() + 0.5).clamp(0.0, 1.0);
                if coverage > 0.0 {
                    mix(
                        &mut self.pixels[y * self.width + x],
                        color,
                        coverage * alpha,
                    );
                }
            }
        }
    }

    /// A filled triangle (pixel centres inside all three edges), blended with `alpha`.
    pub fn triangle(&mut self, p: [(f64, f64); 3], color: Rgb, alpha: f32) {
        let Some((xa, xb, ya, yb)) = self.clamp_box(
            p[0].0.min(p[1].0).min(p[2].0),
            p[0].0.max(p[1].0).max(p[2].0),
            p[0].1.min(p[1].1).min(p[2].1),
            p[0].1.max(p[1].1).max(p[2].1),
        ) else {
            return;
        };
        let area = (p[1].0 - p[0].0) * (p[2].1 - p[0].1) - (p[2].0 - p[0].0) * (p[1].1 - p[0].1);
        if area.abs() < 1e-12 {
            return;
        }
        let s = area.signum();
        let edge = |i: usize, j: usize, x: f64, y: f64| {
            s * ((p[j].0 - p[i].0) * (y - p[i].1) - (p[j].1 - p[i].1) * (x - p[i].0))
        };
        for y in ya..=yb {
            let py = y as f64 + 0.5;
            for x in xa..=xb {
                let px = x as f64 + 0.5;
                if edge(0, 1, px, py) >= 0.0
                    && edge(1, 2, px, py) >= 0.0
                    && edge(2, 0, px, py) >= 0.0
                {
                    mix(&mut self.pixels[y * self.width + x], color, alpha);
                }
            }
        }
    }

    /// The output image: each `SUPERSAMPLE × SUPERSAMPLE` block averaged, as 8-bit RGB rows.
    #[must_use]
    pub fn to_rgb8(&self) -> Vec<u8> {
        let (w, h) = (self.width / SUPERSAMPLE, self.height / SUPERSAMPLE);
        let mut out = Vec::with_capacity(w * h * 3);
        let norm = 1.0 / (SUPERSAMPLE * SUPERSAMPLE) as f32;
        for y in 0..h {
            for x in 0..w {
                let mut acc = [0.0f32; 3];
                for sy in 0..SUPERSAMPLE {
                    for sx in 0..SUPERSAMPLE {
                        let c =
                            self.pixels[(y * SUPERSAMPLE + sy) * self.width + x * SUPERSAMPLE + sx];
                        for k in 0..3 {
                            acc[k] += c[k];
                        }
                    }
                }
                for a in acc {
                    out.push((a * norm * 255.0 + 0.5).clamp(0.0, 255.0) as u8);
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIGHT: Light = Light {
        dir: [0.0, 0.0, -1.0],
        half: [0.0, 0.0, -1.0],
    };

    #[test]
    fn a_disc_covers_its_area() {
        // A disc of radius 20 px covers π·20² ≈ 1256.6 px; anti-aliased coverage sums to it.
        let mut c = Canvas::new(32, 32, [0.0; 3], [0.0; 3]);
        c.disc(32.0, 32.0, 20.0, [1.0, 1.0, 1.0]);
        let sum: f32 = c.pixels.iter().map(|p| p[0]).sum();
        let area = std::f32::consts::PI * 400.0;
        assert!((sum - area).abs() / area < 2e-3, "{sum} vs {area}");
    }

    #[test]
    fn a_sphere_facing_the_light_is_brightest_at_its_centre() {
        let mut c = Canvas::new(32, 32, [0.0; 3], [0.0; 3]);
        c.sphere(32.0, 32.0, 20.0, [1.0, 0.0, 0.0], &LIGHT);
        let at = |x: usize, y: usize| c.pixels[y * 64 + x][0];
        // Lambert: n·l = cos θ falls off from the centre outwards.
        assert!(at(32, 32) > at(42, 32) && at(42, 32) > at(50, 32) && at(50, 32) > 0.0);
        assert_eq!(at(2, 2), 0.0);
    }

    #[test]
    fn a_triangle_covers_half_its_box() {
        let mut c = Canvas::new(50, 50, [0.0; 3], [0.0; 3]);
        c.triangle([(0.0, 0.0), (100.0, 0.0), (0.0, 100.0)], [1.0; 3], 1.0);
        let sum: f32 = c.pixels.iter().map(|p| p[0]).sum();
        assert!((sum - 5000.0).abs() < 101.0, "{sum}");
    }
}

//! A pinhole camera: where it stands, what it looks at, and the perspective projection.

use vsim_math::{Aabb, Real, Vec3};
use vsim_sim_runner::RunError;

/// Vertical field of view of every camera, radians (40°).
pub const FOV_Y: Real = 40.0 * std::f64::consts::PI / 180.0;

/// Depth of the near plane, m: anything closer to the eye is clipped.
pub const NEAR: Real = 1e-3;

/// Direction from the target to the eye of the default camera: in front (+z), a little to
/// the right (+x) and above (+y), so the three axes are all visible.
const DEFAULT_DIRECTION: Vec3 = Vec3::new(0.55, 0.5, 1.0);

/// A camera looking from `eye` at `target`, with +y up (or +z when it looks straight along y).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position, m.
    pub eye: Vec3,
    /// The point looked at, m.
    pub target: Vec3,
}

/// A camera placed for an image of `width × height` pixels: the basis and the focal length.
///
/// A point `p` maps to camera coordinates `x = (p − eye)·r`, `y = (p − eye)·u`,
/// `z = (p − eye)·f` (`z` is the depth), and to the pixel
/// `(W/2 + φ x/z, H/2 − φ y/z)` with `φ = (H/2) / tan(fov_y/2)`.
#[derive(Clone, Copy, Debug)]
pub struct View {
    /// Eye position, m.
    pub eye: Vec3,
    /// Unit right vector `r`.
    pub right: Vec3,
    /// Unit up vector `u`.
    pub up: Vec3,
    /// Unit forward vector `f` (towards the target).
    pub forward: Vec3,
    /// Focal length `φ`, pixels.
    pub focal: Real,
    /// Image centre, pixels.
    pub centre: (Real, Real),
}

impl Camera {
    /// Parses `eye_x,eye_y,eye_z:target_x,target_y,target_z` (metres).
    ///
    /// # Errors
    /// [`RunError::Usage`] when the text is not six finite numbers in that form, or the eye
    /// equals the target.
    pub fn parse(text: &str) -> Result<Self, RunError> {
        let usage = |why: &str| {
            RunError::Usage(format!(
                "--camera {text:?}: {why}; expected eye_x,eye_y,eye_z:target_x,target_y,target_z"
            ))
        };
        let (eye, target) = text.split_once(':').ok_or_else(|| usage("no `:`"))?;
        let vec = |part: &str| -> Result<Vec3, RunError> {
            let v: Vec<Real> = part
                .split(',')
                .map(|s| s.trim().parse::<Real>())
                .collect::<Result<_, _>>()
                .map_err(|_| usage("not a number"))?;
            if v.len() != 3 || !v.iter().all(|x| x.is_finite()) {
                return Err(usage("each point needs three finite numbers"));
            }
            Ok(Vec3::new(v[0], v[1], v[2]))
        };
        let camera = Self {
            eye: vec(eye)?,
            target: vec(target)?,
        };
        if camera.eye.distance(camera.target) < 1e-9 {
            return Err(usage("the eye is at the target"));
        }
        Ok(camera)
    }

    /// The default camera for `bounds`: looks at its centre from the front, a little from the
    /// right and above, at the distance where its bounding sphere (radius `R`) fills the
    /// narrower field of view `α` with a 10 % margin: `d = 1.1 R / sin(α/2)`.
    #[must_use]
    pub fn fit(bounds: &Aabb, aspect: Real) -> Self {
        let centre = bounds.centre();
        let radius = bounds.half_extents().length().max(1e-3);
        let half_y = FOV_Y / 2.0;
        let half_x = (half_y.tan() * aspect).atan();
        let half = half_x.min(half_y);
        let distance = 1.1 * radius / half.sin();
        Self {
            eye: centre + DEFAULT_DIRECTION.normalize() * distance,
            target: centre,
        }
    }

    /// The camera's projection for an image of `width × height` pixels.
    #[must_use]
    pub fn view(&self, width: Real, height: Real) -> View {
        let forward = (self.target - self.eye).normalize();
        let world_up = if forward.y.abs() > 0.999 {
            Vec3::Z
        } else {
            Vec3::Y
        };
        let right = forward.cross(world_up).normalize();
        let up = right.cross(forward);
        View {
            eye: self.eye,
            right,
            up,
            forward,
            focal: (height / 2.0) / (FOV_Y / 2.0).tan(),
            centre: (width / 2.0, height / 2.0),
        }
    }
}

impl View {
    /// Camera coordinates `(x, y, z)` of `p` (`z` is the depth along the view direction).
    #[must_use]
    pub fn to_camera(&self, p: Vec3) -> Vec3 {
        let d = p - self.eye;
        Vec3::new(d.dot(self.right), d.dot(self.up), d.dot(self.forward))
    }

    /// The pixel of camera-space point `c` (which must have `c.z > 0`).
    #[must_use]
    pub fn to_screen(&self, c: Vec3) -> (Real, Real) {
        (
            self.centre.0 + self.focal * c.x / c.z,
            self.centre.1 - self.focal * c.y / c.z,
        )
    }

    /// A world direction expressed in camera coordinates.
    #[must_use]
    pub fn direction_to_camera(&self, d: Vec3) -> Vec3 {
        Vec3::new(d.dot(self.right), d.dot(self.up), d.dot(self.forward))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_accepts_six_numbers_and_refuses_the_rest() {
        let c = Camera::parse("1,2,3:0,0.5,-1").unwrap();
        assert_eq!(c.eye, Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(c.target, Vec3::new(0.0, 0.5, -1.0));
        for bad in [
            "1,2,3",
            "1,2:3,4,5",
            "a,b,c:1,2,3",
            "1,2,3:1,2,3",
            "1,2,inf:0,0,0",
        ] {
            assert!(Camera::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn target_projects_to_the_image_centre_and_fit_keeps_the_box_in_view() {
        let bounds = Aabb::new(Vec3::new(-2.0, 0.0, -2.0), Vec3::new(2.0, 10.0, 2.0));
        let cam = Camera::fit(&bounds, 4.0 / 3.0);
        let view = cam.view(640.0, 480.0);
        let (sx, sy) = view.to_screen(view.to_camera(cam.target));
        assert!((sx - 320.0).abs() < 1e-9 && (sy - 240.0).abs() < 1e-9);
        for i in 0..8 {
            let corner = Vec3::new(
                if i & 1 == 0 { -2.0 } else { 2.0 },
                if i & 2 == 0 { 0.0 } else { 10.0 },
                if i & 4 == 0 { -2.0 } else { 2.0 },
            );
            let (x, y) = view.to_screen(view.to_camera(corner));
            assert!(
                (0.0..640.0).contains(&x) && (0.0..480.0).contains(&y),
                "{corner}"
            );
        }
    }
}

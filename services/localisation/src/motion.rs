//! The omnidirectional odometry motion model: the robot moved `dx` forward, `dy` to the left
//! and turned `dyaw`, in the frame of its previous pose; each particle moves by a sample of
//! that motion with noise growing with the motion (alpha1..5 as in ROS AMCL's omni model).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::{wrap_angle, Particle};

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OdometryDelta {
    pub dx_m: f64,
    pub dy_m: f64,
    pub dyaw_rad: f64,
}

impl OdometryDelta {
    /// The motion from pose `a` to pose `b` (both x, y, yaw in the world), in `a`'s frame.
    pub fn between(a: (f64, f64, f64), b: (f64, f64, f64)) -> Self {
        let (s, c) = a.2.sin_cos();
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        Self {
            dx_m: c * dx + s * dy,
            dy_m: -s * dx + c * dy,
            dyaw_rad: wrap_angle(b.2 - a.2),
        }
    }

    pub fn distance(&self) -> f64 {
        self.dx_m.hypot(self.dy_m)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OmniMotionModel {
    /// Rotation noise from rotation.
    pub alpha1: f64,
    /// Rotation noise from translation.
    pub alpha2: f64,
    /// Translation noise from translation.
    pub alpha3: f64,
    /// Translation noise from rotation.
    pub alpha4: f64,
    /// Strafe noise from translation.
    pub alpha5: f64,
}

impl Default for OmniMotionModel {
    fn default() -> Self {
        Self {
            alpha1: 0.2,
            alpha2: 0.2,
            alpha3: 0.2,
            alpha4: 0.2,
            alpha5: 0.2,
        }
    }
}

fn gauss(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    if sigma <= 0.0 {
        return 0.0;
    }
    sigma * rng.sample::<f64, _>(rand_distr::StandardNormal)
}

impl OmniMotionModel {
    pub fn sample(&self, p: &mut Particle, d: &OdometryDelta, rng: &mut ChaCha8Rng) {
        let trans = d.distance();
        let rot = d.dyaw_rad.abs();
        let heading = d.dy_m.atan2(d.dx_m);
        let trans_sigma = (self.alpha3 * trans * trans + self.alpha4 * rot * rot).sqrt();
        let rot_sigma = (self.alpha1 * rot * rot + self.alpha2 * trans * trans).sqrt();
        let strafe_sigma = (self.alpha4 * rot * rot + self.alpha5 * trans * trans).sqrt();
        let t = trans + gauss(rng, trans_sigma);
        let strafe = gauss(rng, strafe_sigma);
        let r = d.dyaw_rad + gauss(rng, rot_sigma);
        let dir = p.yaw + heading;
        p.x += t * dir.cos() + strafe * (dir + std::f64::consts::FRAC_PI_2).cos();
        p.y += t * dir.sin() + strafe * (dir + std::f64::consts::FRAC_PI_2).sin();
        p.yaw = wrap_angle(p.yaw + r);
    }
}

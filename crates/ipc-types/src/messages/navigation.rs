//! Where the robot is, where it is sent and how fast it is asked to go.

use iceoryx2::prelude::ZeroCopySend;

use crate::Header;

message! {
    /// The robot's pose on the map with its covariance (x, y, yaw; row major).
    pub struct Pose2D as "seeing_eye::Pose2D.v2", size = 144 {
        pub header: Header => "",
        pub x_m: f64 => "m",
        pub y_m: f64 => "m",
        pub yaw_rad: f64 => "rad",
        pub covariance: [f64; 9] => "m^2, m rad, rad^2",
        pub particle_count: u32 => "",
        /// See [`pose_status`].
        pub status: u8 => "",
        pub reserved: [u8; 3] => "",
    }
}

/// Values of [`Pose2D::status`].
pub mod pose_status {
    pub const INITIALISING: u8 = 0;
    pub const TRACKING: u8 = 1;
    pub const LOST: u8 = 2;
}

message! {
    /// Where the planner should take the robot next.
    pub struct NavGoal as "seeing_eye::NavGoal.v2", size = 80 {
        pub header: Header => "",
        pub x_m: f64 => "m",
        pub y_m: f64 => "m",
        pub yaw_rad: f32 => "rad",
        pub tolerance_m: f32 => "m",
        /// Increments with every new goal.
        pub goal_id: u32 => "",
        /// The decision point this goal leads to, or `u32::MAX`.
        pub decision_point_id: u32 => "",
        /// 0: go, 1: stop here.
        pub kind: u8 => "",
        pub reserved: [u8; 7] => "",
    }
}

message! {
    /// A body-frame velocity command for the locomotion controller.
    pub struct VelocityCommand as "seeing_eye::VelocityCommand.v2", size = 56 {
        pub header: Header => "",
        pub vx_m_s: f32 => "m/s",
        pub vy_m_s: f32 => "m/s",
        pub wz_rad_s: f32 => "rad/s",
        pub reserved: u32 => "",
    }
}

/// Capacity of [`Path2D`]: a longer route is thinned to this many points for display.
pub const PATH_MAX_POINTS: usize = 256;

message! {
    /// Points on the map, in order: the planner's route to its goal (`planner/route`) or the
    /// trajectory it chose this cycle (`planner/trajectory`). For watching and recording; no
    /// process steers by it.
    pub struct Path2D as "seeing_eye::Path2D.v1", size = 2104 {
        pub header: Header => "",
        /// Number of valid points.
        pub count: u32 => "",
        /// The goal the path leads to (`NavGoal::goal_id`).
        pub goal_id: u32 => "",
        /// Its length before thinning (m).
        pub length_m: f32 => "m",
        pub reserved: u32 => "",
        pub x_m: [f32; 256] => "m",
        pub y_m: [f32; 256] => "m",
    }
}

impl Path2D {
    /// `points`, thinned evenly to [`PATH_MAX_POINTS`] (first and last kept); non-finite
    /// points are left out.
    pub fn from_points(points: &[(f64, f64)], goal_id: u32) -> Self {
        let finite: Vec<(f64, f64)> = points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        let mut m = Path2D {
            goal_id,
            length_m: finite
                .windows(2)
                .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
                .sum::<f64>() as f32,
            ..Default::default()
        };
        let n = finite.len().min(PATH_MAX_POINTS);
        for k in 0..n {
            let i = if n == finite.len() {
                k
            } else {
                // Evenly by index, ending on the last point.
                (k * (finite.len() - 1)) / (n - 1)
            };
            m.x_m[k] = finite[i].0 as f32;
            m.y_m[k] = finite[i].1 as f32;
        }
        m.count = n as u32;
        m
    }

    /// The valid points (at most [`PATH_MAX_POINTS`], whatever `count` claims).
    pub fn points(&self) -> impl Iterator<Item = (f32, f32)> + '_ {
        let n = (self.count as usize).min(PATH_MAX_POINTS);
        self.x_m[..n]
            .iter()
            .copied()
            .zip(self.y_m[..n].iter().copied())
    }
}

/// Capacity of [`ParticleCloud`]: AMCL keeps 500 to 5,000 particles (60,000 searching
/// globally); a sample of this many shows the spread.
pub const PARTICLE_CLOUD_MAX: usize = 512;

message! {
    /// A sample of the localisation's particles (`localisation/particles`), for watching:
    /// where AMCL thinks the robot might be.
    pub struct ParticleCloud as "seeing_eye::ParticleCloud.v1", size = 8240 {
        pub header: Header => "",
        /// Particles in this sample.
        pub count: u32 => "",
        /// Particles in the filter.
        pub total: u32 => "",
        pub x_m: [f32; 512] => "m",
        pub y_m: [f32; 512] => "m",
        pub yaw_rad: [f32; 512] => "rad",
        /// Normalised over the whole filter.
        pub weight: [f32; 512] => "",
    }
}

//! The trunk's state from the robot's own sensors: orientation and angular velocity from
//! the IMU, linear velocity from the stance legs' kinematics fused with the accelerometer
//! (a complementary filter), height from the stance feet.
//!
//! Two velocities come out. `velocity_world`, the controller's feedback, counts every leg the
//! gait schedules in stance; `odometry_world`, what the process publishes (localisation
//! dead-reckons on it), counts a scheduled leg only while its foot sensor feels the ground.
//! The trot has a flight phase (about a quarter of each half cycle at 0.4 m/s, all four feet
//! in the air), and the scheduled legs in the air read the speed 20% low (0.31 against
//! 0.38 m/s lockstep; after a locomotion restart in the real-time stack as low as 0.1 against
//! 0.4, and AMCL fell 12 m behind). The feedback keeps the schedule's reading on purpose: the
//! gains were tuned on it, and fed the contact-gated value the controller walked a different
//! gait (flight fraction 0.27 -> 0.14) under which the force estimator lost most of its tug
//! signal: retrained on that gait, the detector found 0.18 of the 25 N tugs of `eval
//! tug-detection --trials 100` (see docs/locomotion.md).

use ipc_types::LowState;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use robot_model::RobotModel;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseEstimate {
    pub orientation: UnitQuaternion<f64>,
    pub angular_velocity_world: Vector3<f64>,
    /// The controller's velocity feedback (scheduled stance legs).
    pub velocity_world: Vector3<f64>,
    /// The odometry (scheduled stance legs that touch the ground).
    pub odometry_world: Vector3<f64>,
    pub height_m: f64,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
}

pub struct StateEstimator {
    model: RobotModel,
    velocity_world: Vector3<f64>,
    odometry_world: Vector3<f64>,
    height_m: f64,
    /// Weight of the accelerometer prediction against the leg measurement per step.
    pub trust_prediction: f64,
    /// For the odometry, a scheduled leg counts while its foot sensor reads more than this.
    pub contact_threshold_n: f64,
}

/// Foot position (body frame) and velocity relative to the trunk (body frame) of a leg.
pub fn foot_state(model: &RobotModel, s: &LowState, leg: usize) -> (Vector3<f64>, Vector3<f64>) {
    let q = [
        s.q_rad[3 * leg] as f64,
        s.q_rad[3 * leg + 1] as f64,
        s.q_rad[3 * leg + 2] as f64,
    ];
    let dq = Vector3::new(
        s.dq_rad_s[3 * leg] as f64,
        s.dq_rad_s[3 * leg + 1] as f64,
        s.dq_rad_s[3 * leg + 2] as f64,
    );
    (
        model.foot_position(leg, q),
        model.foot_jacobian(leg, q) * dq,
    )
}

impl StateEstimator {
    pub fn new(model: &RobotModel) -> Self {
        Self {
            model: model.clone(),
            velocity_world: Vector3::zeros(),
            odometry_world: Vector3::zeros(),
            height_m: 0.27,
            trust_prediction: 0.5,
            contact_threshold_n: 10.0,
        }
    }

    pub fn update(&mut self, s: &LowState, stance: [bool; 4], dt_s: f64) -> BaseEstimate {
        let [w, x, y, z] = s.imu_quat_wxyz.map(f64::from);
        let r = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        let gyro = Vector3::new(
            s.imu_gyro_rad_s[0] as f64,
            s.imu_gyro_rad_s[1] as f64,
            s.imu_gyro_rad_s[2] as f64,
        );
        let accel = Vector3::new(
            s.imu_accel_m_s2[0] as f64,
            s.imu_accel_m_s2[1] as f64,
            s.imu_accel_m_s2[2] as f64,
        );
        let a_world = r * accel + Vector3::new(0.0, 0.0, -9.81);
        let predicted = self.velocity_world + a_world * dt_s;
        let odometry_predicted = self.odometry_world + a_world * dt_s;
        let mut sum = Vector3::zeros();
        let mut touching = Vector3::zeros();
        let mut heights = 0.0;
        let mut n = 0;
        let mut n_touching = 0;
        for (leg, on) in stance.iter().enumerate() {
            if !on {
                continue;
            }
            let (p, v) = foot_state(&self.model, s, leg);
            // The ground touches the foot sphere below its centre, and the sphere rolls with
            // the calf: the contact point, not the centre, is at rest.
            let dq = [
                s.dq_rad_s[3 * leg] as f64,
                s.dq_rad_s[3 * leg + 1] as f64,
                s.dq_rad_s[3 * leg + 2] as f64,
            ];
            let calf_rate = Vector3::new(dq[0], dq[1] + dq[2], 0.0);
            let down = r.inverse() * Vector3::new(0.0, 0.0, -self.model.feet[leg].radius_m);
            let p_contact = p + down;
            let v_contact = v + calf_rate.cross(&down);
            // A contact point at rest on the ground: the trunk moves opposite to it.
            let v_trunk = -(r * (v_contact + gyro.cross(&p_contact)));
            sum += v_trunk;
            if s.foot_force_n[leg] as f64 > self.contact_threshold_n {
                touching += v_trunk;
                n_touching += 1;
            }
            heights += -(r * p).z + self.model.feet[leg].radius_m;
            n += 1;
        }
        self.velocity_world = if n > 0 {
            let measured = sum / n as f64;
            predicted * self.trust_prediction + measured * (1.0 - self.trust_prediction)
        } else {
            predicted
        };
        self.odometry_world = if n_touching > 0 {
            let measured = touching / n_touching as f64;
            odometry_predicted * self.trust_prediction + measured * (1.0 - self.trust_prediction)
        } else {
            odometry_predicted
        };
        if n > 0 {
            self.height_m = heights / n as f64;
        }
        let (roll, pitch, yaw) = r.euler_angles();
        BaseEstimate {
            orientation: r,
            angular_velocity_world: r * gyro,
            velocity_world: self.velocity_world,
            odometry_world: self.odometry_world,
            height_m: self.height_m,
            roll,
            pitch,
            yaw,
        }
    }
}

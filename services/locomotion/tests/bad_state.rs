//! Corrupt robot states mid-trot (a NaN joint angle from a bad encoder read, a burst of NaN
//! IMU values from a glitching bus): the node must keep them from its controller, send
//! nothing non-finite, and the robot must walk on without falling.

use ipc_types::{LowCmd, VelocityCommand};
use locomotion::node::LocomotionNode;

mod common;
use common::{a1, sim_on_empty_floor};

fn all_finite(c: &LowCmd) -> bool {
    [
        c.q_rad,
        c.dq_rad_s,
        c.kp_nm_per_rad,
        c.kd_nm_s_per_rad,
        c.tau_ff_nm,
    ]
    .iter()
    .all(|a| a.iter().all(|v| v.is_finite()))
}

#[test]
fn non_finite_states_mid_trot_are_kept_from_the_controller_and_the_robot_walks_on() {
    let model = a1();
    let (mut sim, dt) = sim_on_empty_floor(&model);
    let walk = VelocityCommand {
        vx_m_s: 0.4,
        ..Default::default()
    };
    let mut node = LocomotionNode::new(&model);
    let (mut corrupted, mut non_finite_out) = (0u64, 0u64);
    let mut fell_at = None;
    let mut x_after_burst = None;
    let (burst_from_s, burst_to_s) = (6.0, 6.04);
    let end_s = 10.0;
    for i in 0..(end_s / dt) as usize {
        let t = i as f64 * dt;
        let out = sim.step();
        if sim.robot.non_foot_contact() && fell_at.is_none() {
            fell_at = Some(t);
        }
        if t >= burst_to_s && x_after_burst.is_none() {
            x_after_burst = Some(sim.robot.base().position_m.x);
        }
        let Some(mut s) = out.low_state else { continue };
        // From 3 s: one joint's angle NaN every 0.25 s; then 40 ms of NaN gyro and
        // orientation in every state.
        let sporadic = t >= 3.0 && i % (0.25 / dt) as usize == 0;
        let burst = (burst_from_s..burst_to_s).contains(&t);
        if sporadic {
            s.q_rad[(i / 7) % 12] = f32::NAN;
        }
        if burst {
            s.imu_gyro_rad_s = [f32::NAN; 3];
            s.imu_quat_wxyz[0] = f32::INFINITY;
        }
        corrupted += u64::from(sporadic || burst);
        node.on_command(&walk);
        let cmd = node.step(&s, dt);
        if !all_finite(&cmd) {
            non_finite_out += 1;
        }
        sim.handle_command(&cmd);
    }
    let walked_after = sim.robot.base().position_m.x - x_after_burst.unwrap();
    eprintln!(
        "corrupted {corrupted} states, node rejected {}, fell at {fell_at:?}, walked {walked_after:.2} m \
         in the {:.1} s after the burst, non-finite outputs: controller {} sent {non_finite_out}",
        node.rejected_states,
        end_s - burst_to_s,
        node.non_finite_outputs
    );
    assert!(corrupted > 20, "the test corrupted only {corrupted} states");
    assert_eq!(
        node.rejected_states, corrupted,
        "every corrupt state is counted"
    );
    assert_eq!(non_finite_out, 0, "a non-finite command went to the motors");
    assert_eq!(
        node.non_finite_outputs, 0,
        "the controller produced non-finite commands: a corrupt state reached it"
    );
    assert!(fell_at.is_none(), "fell at {fell_at:?}");
    // 0.4 m/s for ~4 s: a controller poisoned by the NaN would damp and stand still.
    assert!(walked_after > 1.0, "walked on only {walked_after:.2} m");
}

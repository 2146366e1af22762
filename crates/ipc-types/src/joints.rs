//! Joint order: the one place where the hardware's order meets the learned policy's.
//!
//! Inside ipc-types and on the wire, joints are in the Unitree SDK's order FR, FL, RR, RL,
//! each hip, thigh, calf (index = 3 * leg + joint). The paper's training code orders legs
//! FL, FR, RL, RR. Swapping the legs of each pair is its own inverse.

/// Legs in the hardware order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Leg {
    FrontRight = 0,
    FrontLeft = 1,
    RearRight = 2,
    RearLeft = 3,
}

pub const LEGS: [Leg; 4] = [
    Leg::FrontRight,
    Leg::FrontLeft,
    Leg::RearRight,
    Leg::RearLeft,
];
pub const JOINT_NAMES: [&str; 3] = ["hip", "thigh", "calf"];
pub const LEG_NAMES: [&str; 4] = ["FR", "FL", "RR", "RL"];

/// Index of a joint (0 hip, 1 thigh, 2 calf) of a leg in hardware-ordered arrays.
pub const fn index(leg: Leg, joint: usize) -> usize {
    3 * leg as usize + joint
}

/// The leg that sits at `leg` in the other order (FR <-> FL, RR <-> RL).
const fn swap_leg(leg: usize) -> usize {
    leg ^ 1
}

/// Hardware order (FR, FL, RR, RL) to the policy's (FL, FR, RL, RR).
pub fn hardware_to_policy<T: Copy>(hw: &[T; 12]) -> [T; 12] {
    core::array::from_fn(|i| hw[3 * swap_leg(i / 3) + i % 3])
}

/// The policy's order (FL, FR, RL, RR) to the hardware's (FR, FL, RR, RL).
pub fn policy_to_hardware<T: Copy>(policy: &[T; 12]) -> [T; 12] {
    // The permutation is an involution.
    hardware_to_policy(policy)
}

/// "FR_hip" style names in hardware order.
pub fn joint_name(index: usize) -> String {
    format!("{}_{}", LEG_NAMES[index / 3], JOINT_NAMES[index % 3])
}

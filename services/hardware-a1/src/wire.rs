//! The A1's low-level UDP packets (unitree_legged_sdk 3.2/3.3), little endian, packed.
//!
//! `LowCmd` is 610 bytes, `LowState` 771. Twenty motor slots, of which the first twelve are
//! the legs in the SDK's order FR, FL, RR, RL x hip, thigh, calf (the same order as
//! ipc-types). Fixed-point fields: torque x256, Kp x32, Kd x16. The last four bytes are a
//! CRC-32 (polynomial 0x04C11DB7, MSB first, initial 0xFFFFFFFF, no reflection, no final
//! xor) over the packet's 32-bit little-endian words, all but the last (the SDK passes
//! `(sizeof(packet) >> 2) - 1` words: 604 bytes of LowCmd, 764 of LowState).

pub const LOW_CMD_LEN: usize = 610;
pub const LOW_STATE_LEN: usize = 771;
pub const MOTOR_SLOTS: usize = 20;
/// `levelFlag` of low-level packets.
pub const LOW_LEVEL: u8 = 0xff;
/// Motor targets that switch the position and velocity loops off.
pub const POS_STOP: f32 = 2.146e9;
pub const VEL_STOP: f32 = 16000.0;

/// Why a packet was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    #[error("packet is {actual} bytes, expected {expected}")]
    Length { expected: usize, actual: usize },
    #[error("CRC mismatch: packet says {found:#010x}, content gives {computed:#010x}")]
    Crc { found: u32, computed: u32 },
    #[error("levelFlag {0:#04x} is not low level (0xff)")]
    Level(u8),
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
}

/// The SDK's CRC over `bytes.len() / 4 - 1` little-endian words.
pub fn crc32(bytes: &[u8]) -> u32 {
    const POLY: u32 = 0x04C1_1DB7;
    let words = (bytes.len() / 4).saturating_sub(1);
    let mut crc: u32 = 0xFFFF_FFFF;
    for w in bytes[..words * 4].chunks_exact(4) {
        let data = u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
        for bit in (0..32).rev() {
            crc = if crc & 0x8000_0000 != 0 {
                (crc << 1) ^ POLY
            } else {
                crc << 1
            };
            if data & (1 << bit) != 0 {
                crc ^= POLY;
            }
        }
    }
    crc
}

/// The 10-byte header both packets start with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Header {
    pub level_flag: u8,
    pub comm_version: u16,
    pub robot_id: u16,
    pub sn: u32,
    pub band_width: u8,
}

impl Header {
    pub const LOW: Header = Header {
        level_flag: LOW_LEVEL,
        comm_version: 0,
        robot_id: 0,
        sn: 0,
        band_width: 0,
    };

    fn write(&self, b: &mut [u8]) {
        b[0] = self.level_flag;
        b[1..3].copy_from_slice(&self.comm_version.to_le_bytes());
        b[3..5].copy_from_slice(&self.robot_id.to_le_bytes());
        b[5..9].copy_from_slice(&self.sn.to_le_bytes());
        b[9] = self.band_width;
    }

    fn read(b: &[u8]) -> Self {
        Header {
            level_flag: b[0],
            comm_version: u16le(b, 1),
            robot_id: u16le(b, 3),
            sn: u32le(b, 5),
            band_width: b[9],
        }
    }
}

fn u16le(b: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([b[o], b[o + 1]])
}
fn i16le(b: &[u8], o: usize) -> i16 {
    i16::from_le_bytes([b[o], b[o + 1]])
}
fn u32le(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}
fn f32le(b: &[u8], o: usize) -> f32 {
    f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}

/// Saturating fixed point: a value that does not fit is clipped, never wrapped.
fn fixed(v: f32, scale: f32) -> i16 {
    (v * scale).round().clamp(i16::MIN as f32, i16::MAX as f32) as i16
}

/// One motor's command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorCmd {
    pub mode: u8,
    pub q: f32,
    pub dq: f32,
    pub tau: f32,
    pub kp: f32,
    pub kd: f32,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LowCmd {
    pub header: Header,
    pub motors: [MotorCmd; MOTOR_SLOTS],
    pub led: [u8; 12],
    pub wireless_remote: [u8; 40],
    pub reserve: u32,
}

impl Default for LowCmd {
    fn default() -> Self {
        Self {
            header: Header::LOW,
            motors: [MotorCmd::default(); MOTOR_SLOTS],
            led: [0; 12],
            wireless_remote: [0; 40],
            reserve: 0,
        }
    }
}

impl LowCmd {
    /// The packet with its CRC. Fixed-point fields saturate.
    pub fn encode(&self) -> [u8; LOW_CMD_LEN] {
        let mut b = [0u8; LOW_CMD_LEN];
        self.header.write(&mut b);
        for (i, m) in self.motors.iter().enumerate() {
            let o = 10 + 27 * i;
            b[o] = m.mode;
            b[o + 1..o + 5].copy_from_slice(&m.q.to_le_bytes());
            b[o + 5..o + 9].copy_from_slice(&m.dq.to_le_bytes());
            b[o + 9..o + 11].copy_from_slice(&fixed(m.tau, 256.0).to_le_bytes());
            b[o + 11..o + 13].copy_from_slice(&fixed(m.kp, 32.0).to_le_bytes());
            b[o + 13..o + 15].copy_from_slice(&fixed(m.kd, 16.0).to_le_bytes());
        }
        b[550..562].copy_from_slice(&self.led);
        b[562..602].copy_from_slice(&self.wireless_remote);
        b[602..606].copy_from_slice(&self.reserve.to_le_bytes());
        let crc = crc32(&b);
        b[606..610].copy_from_slice(&crc.to_le_bytes());
        b
    }

    pub fn decode(b: &[u8]) -> Result<Self, WireError> {
        check(b, LOW_CMD_LEN)?;
        let mut c = LowCmd {
            header: Header::read(b),
            ..Default::default()
        };
        for (i, m) in c.motors.iter_mut().enumerate() {
            let o = 10 + 27 * i;
            *m = MotorCmd {
                mode: b[o],
                q: f32le(b, o + 1),
                dq: f32le(b, o + 5),
                tau: i16le(b, o + 9) as f32 / 256.0,
                kp: i16le(b, o + 11) as f32 / 32.0,
                kd: i16le(b, o + 13) as f32 / 16.0,
            };
        }
        c.led.copy_from_slice(&b[550..562]);
        c.wireless_remote.copy_from_slice(&b[562..602]);
        c.reserve = u32le(b, 602);
        Ok(c)
    }
}

fn check(b: &[u8], len: usize) -> Result<(), WireError> {
    if b.len() != len {
        return Err(WireError::Length {
            expected: len,
            actual: b.len(),
        });
    }
    let found = u32le(b, len - 4);
    let computed = crc32(b);
    if found != computed {
        return Err(WireError::Crc { found, computed });
    }
    if b[0] != LOW_LEVEL {
        return Err(WireError::Level(b[0]));
    }
    Ok(())
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Imu {
    pub quaternion_wxyz: [f32; 4],
    pub gyroscope: [f32; 3],
    pub accelerometer: [f32; 3],
    pub rpy: [f32; 3],
    pub temperature: i8,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorState {
    pub mode: u8,
    pub q: f32,
    pub dq: f32,
    pub ddq: i16,
    pub tau_est: f32,
    pub q_raw: f32,
    pub dq_raw: f32,
    pub ddq_raw: i16,
    pub temperature: i8,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LowState {
    pub header: Header,
    pub imu: Imu,
    pub motors: [MotorState; MOTOR_SLOTS],
    pub foot_force: [i16; 4],
    pub foot_force_est: [i16; 4],
    pub tick: u32,
    pub wireless_remote: [u8; 40],
    pub reserve: u32,
}

impl Default for LowState {
    fn default() -> Self {
        Self {
            header: Header::LOW,
            imu: Imu::default(),
            motors: [MotorState::default(); MOTOR_SLOTS],
            foot_force: [0; 4],
            foot_force_est: [0; 4],
            tick: 0,
            wireless_remote: [0; 40],
            reserve: 0,
        }
    }
}

impl LowState {
    pub fn encode(&self) -> [u8; LOW_STATE_LEN] {
        let mut b = [0u8; LOW_STATE_LEN];
        self.header.write(&mut b);
        let put = |b: &mut [u8], o: usize, v: &[f32]| {
            for (k, x) in v.iter().enumerate() {
                b[o + 4 * k..o + 4 * k + 4].copy_from_slice(&x.to_le_bytes());
            }
        };
        put(&mut b, 10, &self.imu.quaternion_wxyz);
        put(&mut b, 26, &self.imu.gyroscope);
        put(&mut b, 38, &self.imu.accelerometer);
        put(&mut b, 50, &self.imu.rpy);
        b[62] = self.imu.temperature as u8;
        for (i, m) in self.motors.iter().enumerate() {
            let o = 63 + 32 * i;
            b[o] = m.mode;
            put(&mut b, o + 1, &[m.q, m.dq]);
            b[o + 9..o + 11].copy_from_slice(&m.ddq.to_le_bytes());
            b[o + 11..o + 13].copy_from_slice(&fixed(m.tau_est, 256.0).to_le_bytes());
            put(&mut b, o + 13, &[m.q_raw, m.dq_raw]);
            b[o + 21..o + 23].copy_from_slice(&m.ddq_raw.to_le_bytes());
            b[o + 23] = m.temperature as u8;
        }
        for k in 0..4 {
            b[703 + 2 * k..705 + 2 * k].copy_from_slice(&self.foot_force[k].to_le_bytes());
            b[711 + 2 * k..713 + 2 * k].copy_from_slice(&self.foot_force_est[k].to_le_bytes());
        }
        b[719..723].copy_from_slice(&self.tick.to_le_bytes());
        b[723..763].copy_from_slice(&self.wireless_remote);
        b[763..767].copy_from_slice(&self.reserve.to_le_bytes());
        let crc = crc32(&b);
        b[767..771].copy_from_slice(&crc.to_le_bytes());
        b
    }

    /// Decodes and checks a state packet; NaN or infinite readings are refused.
    pub fn decode(b: &[u8]) -> Result<Self, WireError> {
        check(b, LOW_STATE_LEN)?;
        let get =
            |o: usize, n: usize| -> Vec<f32> { (0..n).map(|k| f32le(b, o + 4 * k)).collect() };
        let arr3 = |v: Vec<f32>| [v[0], v[1], v[2]];
        let q = get(10, 4);
        let imu = Imu {
            quaternion_wxyz: [q[0], q[1], q[2], q[3]],
            gyroscope: arr3(get(26, 3)),
            accelerometer: arr3(get(38, 3)),
            rpy: arr3(get(50, 3)),
            temperature: b[62] as i8,
        };
        let mut s = LowState {
            header: Header::read(b),
            imu,
            ..Default::default()
        };
        for (i, m) in s.motors.iter_mut().enumerate() {
            let o = 63 + 32 * i;
            *m = MotorState {
                mode: b[o],
                q: f32le(b, o + 1),
                dq: f32le(b, o + 5),
                ddq: i16le(b, o + 9),
                tau_est: i16le(b, o + 11) as f32 / 256.0,
                q_raw: f32le(b, o + 13),
                dq_raw: f32le(b, o + 17),
                ddq_raw: i16le(b, o + 21),
                temperature: b[o + 23] as i8,
            };
        }
        for k in 0..4 {
            s.foot_force[k] = i16le(b, 703 + 2 * k);
            s.foot_force_est[k] = i16le(b, 711 + 2 * k);
        }
        s.tick = u32le(b, 719);
        s.wireless_remote.copy_from_slice(&b[723..763]);
        s.reserve = u32le(b, 763);
        let imu_ok = [
            s.imu.quaternion_wxyz.as_slice(),
            &s.imu.gyroscope,
            &s.imu.accelerometer,
            &s.imu.rpy,
        ]
        .iter()
        .all(|v| v.iter().all(|x| x.is_finite()));
        if !imu_ok {
            return Err(WireError::NonFinite("IMU"));
        }
        if !s.motors[..12]
            .iter()
            .all(|m| m.q.is_finite() && m.dq.is_finite())
        {
            return Err(WireError::NonFinite("motor state"));
        }
        Ok(s)
    }
}

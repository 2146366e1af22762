//! The A1's packets: exact sizes, field positions, fixed-point scaling, and a CRC that
//! agrees with an independent implementation.

use hardware_a1::wire::{crc32, LowCmd, LowState, MotorCmd, WireError, LOW_CMD_LEN, LOW_STATE_LEN};

// CRC values computed independently, by this Python over the same byte patterns:
//
//   def crc32_core(data):
//       crc, poly = 0xFFFFFFFF, 0x04C11DB7
//       for i in range(len(data) // 4 - 1):
//           w = struct.unpack_from('<I', data, 4 * i)[0]; xbit = 1 << 31
//           for _ in range(32):
//               crc = ((crc << 1) & 0xFFFFFFFF) ^ poly if crc & 0x80000000 else (crc << 1) & 0xFFFFFFFF
//               if w & xbit: crc ^= poly
//               xbit >>= 1
//       return crc
const CRC_ZERO_CMD: u32 = 0xa481_9405; // 610 bytes, zero but levelFlag 0xff
const CRC_PATTERN_CMD: u32 = 0x9a75_244b; // 610 bytes, byte i = (7 i + 3) % 251
const CRC_PATTERN_STATE: u32 = 0x6b0a_51fe; // 771 bytes, byte i = (13 i + 1) % 253
const CRC_ONE_ZERO_WORD: u32 = 0xc704_dd7b; // 8 zero bytes: one word, the CRC-32/MPEG-2 of 0u32

#[test]
fn crc_matches_the_independent_values() {
    let mut zero = vec![0u8; 610];
    zero[0] = 0xff;
    assert_eq!(crc32(&zero), CRC_ZERO_CMD);
    let p: Vec<u8> = (0..610).map(|i| ((i * 7 + 3) % 251) as u8).collect();
    assert_eq!(crc32(&p), CRC_PATTERN_CMD);
    let s: Vec<u8> = (0..771).map(|i| ((i * 13 + 1) % 253) as u8).collect();
    assert_eq!(crc32(&s), CRC_PATTERN_STATE);
    assert_eq!(crc32(&[0u8; 8]), CRC_ONE_ZERO_WORD);
}

#[test]
fn low_cmd_layout_and_round_trip() {
    let mut c = LowCmd::default();
    c.motors[1] = MotorCmd {
        mode: 0x0A,
        q: 0.8,
        dq: -1.5,
        tau: 2.5,
        kp: 20.0,
        kd: 0.5,
    };
    c.motors[11] = MotorCmd {
        mode: 0x0A,
        q: -1.5,
        dq: 0.0,
        tau: -0.25,
        kp: 30.0,
        kd: 1.0,
    };
    c.wireless_remote[3] = 7;
    let b = c.encode();
    assert_eq!(b.len(), LOW_CMD_LEN);
    assert_eq!(b[0], 0xff);
    // Motor 1 starts at 10 + 27.
    let o = 37;
    assert_eq!(b[o], 0x0A);
    assert_eq!(f32::from_le_bytes(b[o + 1..o + 5].try_into().unwrap()), 0.8);
    assert_eq!(i16::from_le_bytes([b[o + 9], b[o + 10]]), 640, "tau x 256");
    assert_eq!(i16::from_le_bytes([b[o + 11], b[o + 12]]), 640, "Kp x 32");
    assert_eq!(i16::from_le_bytes([b[o + 13], b[o + 14]]), 8, "Kd x 16");
    assert_eq!(b[562 + 3], 7, "wireless remote at 562");
    assert_eq!(
        u32::from_le_bytes(b[606..610].try_into().unwrap()),
        crc32(&b)
    );
    let back = LowCmd::decode(&b).unwrap();
    assert_eq!(back, c);
}

#[test]
fn fixed_point_saturates_instead_of_wrapping() {
    let mut c = LowCmd::default();
    c.motors[0] = MotorCmd {
        mode: 0x0A,
        q: 0.0,
        dq: 0.0,
        tau: 500.0,
        kp: 5000.0,
        kd: -5000.0,
    };
    let back = LowCmd::decode(&c.encode()).unwrap();
    assert!((back.motors[0].tau - 32767.0 / 256.0).abs() < 1e-3);
    assert!((back.motors[0].kp - 32767.0 / 32.0).abs() < 1e-3);
    assert!((back.motors[0].kd - (-32768.0 / 16.0)).abs() < 1e-3);
}

#[test]
fn low_state_layout_and_round_trip() {
    let mut s = LowState {
        tick: 123_456,
        ..Default::default()
    };
    s.imu.quaternion_wxyz = [1.0, 0.0, 0.0, 0.0];
    s.imu.accelerometer = [0.1, 0.2, 9.8];
    s.imu.rpy = [0.01, -0.02, 1.5];
    s.motors[4].q = 0.9;
    s.motors[4].dq = 2.0;
    s.motors[4].tau_est = -3.5;
    s.foot_force = [10, 20, 30, 40];
    let b = s.encode();
    assert_eq!(b.len(), LOW_STATE_LEN);
    assert_eq!(
        f32::from_le_bytes(b[10..14].try_into().unwrap()),
        1.0,
        "quaternion w at 10"
    );
    assert_eq!(
        f32::from_le_bytes(b[38..42].try_into().unwrap()),
        0.1,
        "accelerometer at 38"
    );
    let o = 63 + 32 * 4;
    assert_eq!(f32::from_le_bytes(b[o + 1..o + 5].try_into().unwrap()), 0.9);
    assert_eq!(
        i16::from_le_bytes([b[o + 11], b[o + 12]]),
        -896,
        "tauEst x 256"
    );
    assert_eq!(i16::from_le_bytes([b[705], b[706]]), 20, "footForce at 703");
    assert_eq!(
        u32::from_le_bytes(b[719..723].try_into().unwrap()),
        123_456,
        "tick at 719"
    );
    assert_eq!(LowState::decode(&b).unwrap(), s);
}

#[test]
fn short_long_and_corrupted_packets_are_refused() {
    let b = LowState::default().encode();
    assert!(matches!(
        LowState::decode(&b[..770]),
        Err(WireError::Length { .. })
    ));
    let mut long = b.to_vec();
    long.push(0);
    assert!(matches!(
        LowState::decode(&long),
        Err(WireError::Length { .. })
    ));
    for pos in [0usize, 10, 400, 700, 763] {
        let mut bad = b;
        bad[pos] ^= 0x01;
        assert!(
            matches!(LowState::decode(&bad), Err(WireError::Crc { .. })),
            "flip at {pos}"
        );
    }
    let c = LowCmd::default().encode();
    let mut bad = c;
    bad[606] ^= 0xff;
    assert!(matches!(LowCmd::decode(&bad), Err(WireError::Crc { .. })));
    assert!(matches!(
        LowCmd::decode(&c[..600]),
        Err(WireError::Length { .. })
    ));
    // A high-level packet (levelFlag 0x00) with a good CRC is not for us.
    let mut high = LowCmd::default();
    high.header.level_flag = 0x00;
    assert!(matches!(
        LowCmd::decode(&high.encode()),
        Err(WireError::Level(0))
    ));
}

#[test]
fn non_finite_readings_are_refused() {
    let mut s = LowState::default();
    s.motors[2].q = f32::NAN;
    assert!(matches!(
        LowState::decode(&s.encode()),
        Err(WireError::NonFinite(_))
    ));
    let mut s = LowState::default();
    s.imu.gyroscope[1] = f32::INFINITY;
    assert!(matches!(
        LowState::decode(&s.encode()),
        Err(WireError::NonFinite(_))
    ));
}

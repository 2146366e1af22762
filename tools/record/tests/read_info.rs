//! `record info` on damaged recordings: an error, never an abort.

use std::collections::BTreeMap;
use std::io::Cursor;

/// An uncompressed recording of `n` messages on one raw channel, and the offsets at which
/// each message record's length field sits.
fn recording(n: u64) -> (Vec<u8>, Vec<usize>) {
    let mut bytes = Vec::new();
    {
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(Cursor::new(&mut bytes))
            .unwrap();
        let schema = w
            .add_schema("seeing_eye::LowState.v2", "raw", b"{}")
            .unwrap();
        let channel = w
            .add_channel(
                schema,
                "robot/low_state",
                record::RAW_ENCODING,
                &BTreeMap::new(),
            )
            .unwrap();
        for i in 0..n {
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: i as u32,
                    log_time: 1_000 + i,
                    publish_time: 1_000 + i,
                },
                &[0u8; 16],
            )
            .unwrap();
        }
        w.finish().unwrap();
    }
    // A message record: opcode 0x05, then its u64 length (2 + 4 + 8 + 8 + 16 = 38).
    let len = 38u64.to_le_bytes();
    let at: Vec<usize> = (0..bytes.len() - 9)
        .filter(|&i| bytes[i] == 0x05 && bytes[i + 1..i + 9] == len)
        .map(|i| i + 1)
        .collect();
    (bytes, at)
}

#[test]
fn an_intact_recording_is_counted() {
    let (bytes, at) = recording(5);
    assert_eq!(at.len(), 5, "message records found");
    let info = record::read_info(&bytes);
    assert!(info.error.is_none(), "{:?}", info.error);
    let (ty, count, first, last) = &info.topics["robot/low_state"];
    assert_eq!(
        (ty.as_str(), *count, *first, *last),
        ("seeing_eye::LowState.v2", 5, 1_000, 1_004)
    );
}

/// Found by stack-tests/tests/fuzz_inputs.rs: a record length inside a chunk of 2^58 made the mcap
/// crate's MessageStream reserve that much and abort the whole process.
#[test]
fn a_huge_record_length_inside_a_chunk_is_an_error_not_an_abort() {
    let (mut bytes, at) = recording(5);
    bytes[at[2]..at[2] + 8].copy_from_slice(&(1u64 << 58).to_le_bytes());
    let info = record::read_info(&bytes);
    let e = info.error.expect("an error");
    assert!(e.contains("exceeds limit"), "{e}");
    // What came before the damage is still counted.
    assert_eq!(info.topics["robot/low_state"].1, 2);
}

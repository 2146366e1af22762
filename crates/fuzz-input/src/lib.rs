//! Seeded input mutation for the no-panic tests (on stable Rust, inside `cargo test`).
//!
//! A parser of files or packets must answer every input with a value or an error: never a
//! panic. [`check`] feeds one a stream of broken variants of valid inputs (bit flips, bytes set
//! to boundary values, truncations, duplicated and deleted ranges, splices, and for text,
//! numbers swapped for extremes such as `nan`, `-1` and `1e308`, lines dropped or repeated) and
//! catches any panic, writing the input that caused it to `target/fuzz-crashes/` and failing
//! with its path, so that it can be kept as a regression test.
//!
//! Cases per target: [`DEFAULT_CASES`] in a plain `cargo test`; `SEEING_EYE_FUZZ_CASES=N` for a
//! longer run. `SEEING_EYE_FUZZ_SEED=S` moves the stream (the default is fixed, so a failure
//! repeats). An abort (a failed allocation, a stack overflow) kills the test process before
//! anything can be saved: rerun with `SEEING_EYE_FUZZ_KEEP_EACH=1`, which writes each input to
//! `target/fuzz-crashes/NAME-current.bin` before it is parsed.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Cases per target in a plain `cargo test`: enough to reach every mutation kind on every
/// seed input many times over, bounded so the whole set stays within seconds.
pub const DEFAULT_CASES: usize = 1500;

/// Cases per target for this run.
pub fn cases() -> usize {
    std::env::var("SEEING_EYE_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_CASES)
}

fn base_seed() -> u64 {
    std::env::var("SEEING_EYE_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x5EE1_0E7E)
}

/// Values at the edges of what a byte, a count or a length field usually holds.
const BOUNDARY_BYTES: [u8; 8] = [0x00, 0x01, 0x7F, 0x80, 0xFE, 0xFF, b'\n', b'"'];
/// Replacements for a number in text.
const EXTREME_NUMBERS: [&str; 14] = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "1e-320",
    "18446744073709551616",
    "-9223372036854775809",
    "4294967295",
    "2147483648",
    "0.0000001",
    "999999999",
];

/// Makes broken variants of inputs.
pub struct Mutator {
    rng: ChaCha8Rng,
}

impl Mutator {
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// One to four byte-level mutations of `input`; `donor` is spliced from.
    pub fn bytes(&mut self, input: &[u8], donor: &[u8]) -> Vec<u8> {
        let mut out = input.to_vec();
        for _ in 0..self.rng.random_range(1..=4) {
            self.one_byte_mutation(&mut out, donor);
        }
        out
    }

    fn one_byte_mutation(&mut self, out: &mut Vec<u8>, donor: &[u8]) {
        let r = &mut self.rng;
        let len = out.len();
        match r.random_range(0..8) {
            0 if len > 0 => {
                let i = r.random_range(0..len);
                out[i] ^= 1 << r.random_range(0..8);
            }
            1 if len > 0 => {
                let i = r.random_range(0..len);
                out[i] = BOUNDARY_BYTES[r.random_range(0..BOUNDARY_BYTES.len())];
            }
            2 if len > 0 => out.truncate(r.random_range(0..len)),
            3 if len > 0 => {
                let a = r.random_range(0..len);
                let b = r.random_range(a..=len.min(a + 64));
                out.drain(a..b);
            }
            4 if len > 0 => {
                let a = r.random_range(0..len);
                let b = r.random_range(a..=len.min(a + 64));
                let copy: Vec<u8> = out[a..b].to_vec();
                let at = r.random_range(0..=out.len());
                out.splice(at..at, copy);
            }
            5 => {
                let at = r.random_range(0..=len);
                let n = r.random_range(1..=16);
                let noise: Vec<u8> = (0..n).map(|_| r.random()).collect();
                out.splice(at..at, noise);
            }
            6 if !donor.is_empty() => {
                let a = r.random_range(0..donor.len());
                let b = r.random_range(a..=donor.len().min(a + 256));
                let at = r.random_range(0..=len);
                out.splice(at..at, donor[a..b].iter().copied());
            }
            7 if len >= 4 => {
                // A little- or big-endian u32 at a random offset set to a boundary value: the
                // length and count fields of binary formats.
                let i = r.random_range(0..len - 3);
                let v: u32 = [0, 1, 0x7FFF_FFFF, 0x8000_0000, u32::MAX][r.random_range(0..5)];
                let b = if r.random() {
                    v.to_le_bytes()
                } else {
                    v.to_be_bytes()
                };
                out[i..i + 4].copy_from_slice(&b);
            }
            _ => out.push(r.random()),
        }
    }

    /// One to three text-level mutations of `input` (numbers, lines), sometimes followed by
    /// a byte-level one; the result may not be valid UTF-8 only when a byte mutation ran, in
    /// which case it is decoded lossily.
    pub fn text(&mut self, input: &str) -> String {
        let mut lines: Vec<String> = input.lines().map(str::to_string).collect();
        for _ in 0..self.rng.random_range(1..=3) {
            let r = &mut self.rng;
            if lines.is_empty() {
                lines.push(String::new());
            }
            let i = r.random_range(0..lines.len());
            match r.random_range(0..6) {
                0 | 1 => {
                    if let Some(line) = replace_a_number(&lines[i], r) {
                        lines[i] = line;
                    }
                }
                2 => {
                    lines.remove(i);
                }
                3 => {
                    let l = lines[i].clone();
                    lines.insert(i, l);
                }
                4 => {
                    let j = r.random_range(0..lines.len());
                    lines.swap(i, j);
                }
                _ => {
                    let cut = r.random_range(0..=lines[i].len());
                    let cut = (0..=cut)
                        .rev()
                        .find(|c| lines[i].is_char_boundary(*c))
                        .unwrap_or(0);
                    lines[i].truncate(cut);
                }
            }
        }
        let text = lines.join("\n");
        if self.rng.random_range(0..4) == 0 {
            let b = self.bytes(text.as_bytes(), &[]);
            String::from_utf8_lossy(&b).into_owned()
        } else {
            text
        }
    }

    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.rng.random_range(0..items.len())]
    }
}

/// `line` with one of its numbers replaced by an extreme value, if it has one.
fn replace_a_number(line: &str, r: &mut ChaCha8Rng) -> Option<String> {
    let bytes = line.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i].is_ascii_digit() {
            let start = if i > 0 && bytes[i - 1] == b'-' {
                i - 1
            } else {
                i
            };
            while i < bytes.len()
                && (bytes[i].is_ascii_digit() || matches!(bytes[i], b'.' | b'e' | b'E'))
            {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    if spans.is_empty() {
        return None;
    }
    let (a, b) = spans[r.random_range(0..spans.len())];
    let with = EXTREME_NUMBERS[r.random_range(0..EXTREME_NUMBERS.len())];
    Some(format!("{}{}{}", &line[..a], with, &line[b..]))
}

/// What a run of [`check`] saw.
#[derive(Debug, Clone, Copy, Default)]
pub struct Outcome {
    pub cases: usize,
    pub accepted: usize,
    pub rejected: usize,
}

/// Feeds `cases()` mutated variants of `seeds` to `parse`, which returns whether it accepted
/// the input (`Ok`) or rejected it (`Err(reason)`). A panic fails the test after the input is
/// saved; so does a rejection `judge` does not like (an error that names no file or field).
/// The unmutated seeds go first and must be accepted.
pub fn check(
    target: &str,
    seeds: &[Vec<u8>],
    mutate: &mut dyn FnMut(&mut Mutator, &[u8], &[u8]) -> Vec<u8>,
    parse: &dyn Fn(&[u8]) -> Result<(), String>,
    judge: &dyn Fn(&str) -> Result<(), String>,
) -> Outcome {
    assert!(!seeds.is_empty(), "{target}: no seed inputs");
    for (k, s) in seeds.iter().enumerate() {
        if let Err(e) = parse(s) {
            panic!("{target}: seed input {k} is rejected before any mutation: {e}");
        }
    }
    let n = cases();
    let mut m = Mutator::new(base_seed() ^ hash(target));
    let mut outcome = Outcome::default();
    // Quiet the default hook while cases run: a caught panic is reported below, once.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut failure = None;
    let keep_each = std::env::var_os("SEEING_EYE_FUZZ_KEEP_EACH").is_some();
    for case in 0..n {
        let k = m.rng.random_range(0..seeds.len());
        let donor = &seeds[m.rng.random_range(0..seeds.len())];
        let input = mutate(&mut m, &seeds[k], donor);
        if keep_each {
            // An abort (a failed allocation, a stack overflow) cannot be caught: the input
            // that caused one is the last one written here.
            save_as(target, "current", &input);
        }
        match catch_unwind(AssertUnwindSafe(|| parse(&input))) {
            Ok(Ok(())) => outcome.accepted += 1,
            Ok(Err(why)) => {
                outcome.rejected += 1;
                if let Err(bad) = judge(&why) {
                    failure = Some((case, input, format!("rejected without saying where: {bad}")));
                    break;
                }
            }
            Err(p) => {
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "a panic".into());
                failure = Some((case, input, format!("panicked: {msg}")));
                break;
            }
        }
        outcome.cases += 1;
    }
    std::panic::set_hook(hook);
    if let Some((case, input, what)) = failure {
        let path = save(target, &input);
        panic!(
            "{target}: case {case} {what}; the input is in {} ({} bytes): keep it as a regression test",
            path.display(),
            input.len()
        );
    }
    eprintln!(
        "fuzz {target}: {} cases, {} accepted, {} rejected with an error, no panic",
        outcome.cases, outcome.accepted, outcome.rejected
    );
    outcome
}

fn hash(s: &str) -> u64 {
    // FNV-1a: a stable per-target stream.
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

fn save(target: &str, input: &[u8]) -> PathBuf {
    save_as(
        target,
        &format!("{:016x}", hash(&String::from_utf8_lossy(input))),
        input,
    )
}

fn save_as(target: &str, tag: &str, input: &[u8]) -> PathBuf {
    // Beside the build: a test binary runs from <target>/<profile>/deps/.
    let dir = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .or_else(|| {
            let exe = std::env::current_exe().ok()?;
            Some(exe.parent()?.parent()?.parent()?.to_path_buf())
        })
        .unwrap_or_else(std::env::temp_dir)
        .join("fuzz-crashes");
    let _ = std::fs::create_dir_all(&dir);
    let name: String = target
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    let path = dir.join(format!("{name}-{tag}.bin"));
    let _ = std::fs::write(&path, input);
    std::fs::canonicalize(&path).unwrap_or(path)
}

/// Byte-level mutation, for [`check`].
pub fn binary(m: &mut Mutator, input: &[u8], donor: &[u8]) -> Vec<u8> {
    m.bytes(input, donor)
}

/// Text-level mutation (of UTF-8 seeds), for [`check`].
pub fn textual(m: &mut Mutator, input: &[u8], _donor: &[u8]) -> Vec<u8> {
    m.text(&String::from_utf8_lossy(input)).into_bytes()
}

/// A judge that takes any error.
pub fn any_error(_: &str) -> Result<(), String> {
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mutations_change_inputs_and_repeat_with_the_seed() {
        let input = b"resolution: 0.05\norigin: [-1.0, 2.5, 0.0]\n".to_vec();
        let run = |seed| {
            let mut m = Mutator::new(seed);
            (0..50)
                .map(|_| m.text(std::str::from_utf8(&input).unwrap()))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(1), run(1));
        let variants = run(1);
        let changed = variants
            .iter()
            .filter(|v| v.as_bytes() != input.as_slice())
            .count();
        assert!(changed > 40, "{changed} of 50 changed");
        assert!(variants
            .iter()
            .any(|v| EXTREME_NUMBERS.iter().any(|n| v.contains(n))));
    }

    #[test]
    fn a_panicking_parser_is_caught_and_its_input_saved() {
        let seeds = vec![b"ok".to_vec()];
        let r = std::panic::catch_unwind(|| {
            check(
                "self-test",
                &seeds,
                &mut binary,
                &|b| {
                    if b.len() != 2 {
                        panic!("length {}", b.len());
                    }
                    Ok(())
                },
                &any_error,
            )
        });
        let msg = *r.expect_err("must fail").downcast::<String>().unwrap();
        assert!(
            msg.contains("panicked: length") && msg.contains("fuzz-crashes"),
            "{msg}"
        );
    }
}

//! The seed ranges that keep evaluation trials out of training and tuning.
//!
//! Every random trial in this project is a function of a seed. A controller tuned or trained
//! on the seeds an evaluation then judges it on has seen the test: the evaluation would
//! measure memory, not robustness. So the seeds are split once, here:
//! - [`TRAINING`]: the `--seed` of every training and tuning command (`train ...`, and any
//!   tuning run a person does through the libraries); what they derive from it goes through
//!   [`training_stream`], which never lands in the evaluation range;
//! - [`EVALUATION`]: the seeds of `eval force-tolerance`, `eval robustness`, `eval
//!   tug-detection` and `eval demo`, which refuse any other ([`check_evaluation`]).
//!
//! The held-out push kinds (`handle`, `turning`, `double`) are the other half of the rule:
//! no training or tuning command uses them at all.

use std::ops::Range;

/// Seeds of training and tuning commands.
pub const TRAINING: Range<u64> = 0..1_000_000_000;
/// Seeds of evaluations: trial k of an evaluation from seed s uses s + 1 + k.
pub const EVALUATION: Range<u64> = 1_000_000_000..2_000_000_000;

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum SeedError {
    #[error(
        "seed {seed} is a training seed ({}..{}): an evaluation judges on seeds no training or tuning run drew, {}..{} (the default is {})",
        TRAINING.start, TRAINING.end, EVALUATION.start, EVALUATION.end, EVALUATION.start
    )]
    TrainingSeedInEvaluation { seed: u64 },
    #[error(
        "seeds {first}..={last} leave the evaluation range {}..{}: start lower or run fewer trials",
        EVALUATION.start, EVALUATION.end
    )]
    OutsideEvaluation { first: u64, last: u64 },
    #[error(
        "seed {seed} is outside the training range {}..{}: the seeds from {} on are kept for evaluations",
        TRAINING.start, TRAINING.end, EVALUATION.start
    )]
    NotATrainingSeed { seed: u64 },
}

/// Checks that an evaluation from `seed` with `trials` trials (seeds `seed` to
/// `seed + trials + 1`, the references included) stays in [`EVALUATION`].
pub fn check_evaluation(seed: u64, trials: usize) -> Result<(), SeedError> {
    if TRAINING.contains(&seed) {
        return Err(SeedError::TrainingSeedInEvaluation { seed });
    }
    let last = seed.saturating_add(trials as u64 + 1);
    if !EVALUATION.contains(&seed) || !EVALUATION.contains(&last) {
        return Err(SeedError::OutsideEvaluation { first: seed, last });
    }
    Ok(())
}

/// Checks a training or tuning command's `--seed`.
pub fn check_training(seed: u64) -> Result<(), SeedError> {
    if TRAINING.contains(&seed) {
        Ok(())
    } else {
        Err(SeedError::NotATrainingSeed { seed })
    }
}

/// Checks that a tuning run from `seed` with `trials` trials (seeds `seed` to
/// `seed + trials + 1`, counted as [`check_evaluation`] counts them) stays in [`TRAINING`]:
/// the tuning walks and trials (`eval demo --tuning`, `eval tug-detection --tuning`) judge
/// nothing an evaluation will.
pub fn check_tuning(seed: u64, trials: usize) -> Result<(), SeedError> {
    check_training(seed)?;
    check_training(seed.saturating_add(trials as u64 + 1))
}

/// A seed a training command derived (by hashing or arithmetic), moved out of
/// [`EVALUATION`] if it fell in: unchanged otherwise, so that runs from before the split
/// repeat exactly unless they drew an evaluation seed.
pub fn training_stream(derived: u64) -> u64 {
    if EVALUATION.contains(&derived) {
        // Up into the unused range above the evaluation's, keeping distinct seeds distinct.
        derived + (EVALUATION.end - EVALUATION.start) * 2
    } else {
        derived
    }
}

// The two ranges never overlap: checked when the crate builds, whatever changes them.
const _: () = assert!(TRAINING.end <= EVALUATION.start);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_disjoint_and_checked() {
        assert!(check_evaluation(EVALUATION.start, 1000).is_ok());
        assert_eq!(
            check_evaluation(1, 10),
            Err(SeedError::TrainingSeedInEvaluation { seed: 1 })
        );
        // The last trial's seed must stay inside too.
        assert!(check_evaluation(EVALUATION.end - 5, 10).is_err());
        assert!(check_training(5).is_ok());
        assert!(check_training(EVALUATION.start).is_err());
        assert!(check_tuning(5, 100).is_ok());
        // A tuning run may not walk into the evaluation seeds.
        assert!(check_tuning(TRAINING.end - 5, 10).is_err());
    }

    #[test]
    fn derived_training_seeds_never_land_in_the_evaluation_range() {
        for z in [
            EVALUATION.start,
            EVALUATION.start + 12_345,
            EVALUATION.end - 1,
        ] {
            let moved = training_stream(z);
            assert!(!EVALUATION.contains(&moved), "{z} -> {moved}");
            assert!(!TRAINING.contains(&moved), "{z} -> {moved}");
        }
        assert_ne!(
            training_stream(EVALUATION.start),
            training_stream(EVALUATION.start + 1)
        );
        // Below and above the range nothing moves.
        assert_eq!(training_stream(7), 7);
        assert_eq!(training_stream(u64::MAX), u64::MAX);
    }
}

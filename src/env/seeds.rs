//! Seed ranges: evaluation draws its episodes from a range that training never uses, so that no
//! evaluation episode was ever seen in training (the paper: "random seeds different from those in
//! the training stage").

use std::ops::Range;

/// Seeds of evaluation episodes. Training refuses any seed in this range.
pub const EVALUATION: Range<u64> = 1_000_000_000..2_000_000_000;

/// The default first evaluation seed.
pub const EVALUATION_BASE: u64 = EVALUATION.start;

/// The default first seed of a tuning run (`dqgat eval --tuning`): training seeds, below the
/// evaluation range with room for the recounts (`base + k·10⁶ + i`), and above the few thousand
/// that training's actors start from (`run.base_seed + id`, then per episode).
pub const TUNING_BASE: u64 = 900_000_000;

/// Whether `first..first + count` lies inside the evaluation range.
pub fn is_evaluation(first: u64, count: u64) -> bool {
    first >= EVALUATION.start && first.saturating_add(count) <= EVALUATION.end
}

/// Whether `first..first + count` shares a seed with the evaluation range.
pub fn overlaps_evaluation(first: u64, count: u64) -> bool {
    first < EVALUATION.end && first.saturating_add(count) > EVALUATION.start
}

/// A refusal for training seeds that overlap evaluation's, as one line naming the fix.
pub fn check_training(first: u64, count: u64) -> Result<(), String> {
    if overlaps_evaluation(first, count) {
        return Err(format!(
            "training seeds {first}..{} overlap the evaluation seeds {}..{}: pick a base seed below {}",
            first.saturating_add(count),
            EVALUATION.start,
            EVALUATION.end,
            EVALUATION.start.saturating_sub(count)
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_refuses_evaluation_seeds() {
        assert!(check_training(0, 1_000_000).is_ok());
        assert!(check_training(EVALUATION.start - 10, 10).is_ok());
        let err = check_training(EVALUATION.start - 10, 11).unwrap_err();
        assert!(err.contains("overlap the evaluation seeds"), "{err}");
        assert!(check_training(EVALUATION.start + 5, 1).is_err());
        assert!(check_training(EVALUATION.end, 100).is_ok());
        assert!(is_evaluation(EVALUATION_BASE, 300));
        assert!(!is_evaluation(1, 300));
        assert!(!overlaps_evaluation(TUNING_BASE, 6_000_000 + 300), "a tuning run's recounts stay clear");
    }
}

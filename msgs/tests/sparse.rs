//! The sparse transitions of `HsmmModel` (`transition_from`, `transition_to`,
//! `transition_probabilities`): a dense model goes through the message and back
//! bit for bit, and every malformed list is refused naming the entry.

mod common;

use common::{chain_model, LEFT};
use hsmm::{Model, ModelError};
use msgs::convert::ConvertError;
use msgs::{from_cdr, to_cdr, HsmmModel};
use nalgebra::DMatrix;
use proptest::prelude::*;

fn convert(msg: &HsmmModel) -> Result<Model, ConvertError> {
    Model::try_from(msg)
}

/// `chain_model(k)` with transitions `a` (end probabilities made consistent: 1
/// for a terminal state, 0.25 for state 0 when it is not terminal, else 0).
fn with_transitions(k: usize, a: DMatrix<f64>) -> Model {
    let mut m = chain_model(k, &LEFT);
    m.end_probabilities = (0..k)
        .map(|i| {
            if a.row(i).iter().all(|&x| x == 0.0) {
                1.0
            } else if i == 0 {
                0.25
            } else {
                0.0
            }
        })
        .collect();
    m.transitions = a;
    m
}

/// A branching 5-state model: 0 → {1, 2}, 1 → 3, 2 → {3, 4}; 3 and 4 terminal
/// (3 in the middle of the index range). Probabilities that are not short
/// binary fractions, so a lost bit would show.
fn branching() -> Model {
    let mut a = DMatrix::zeros(5, 5);
    a[(0, 1)] = 0.1;
    a[(0, 2)] = 0.9;
    a[(1, 3)] = 1.0;
    a[(2, 3)] = 1.0 / 3.0;
    a[(2, 4)] = 2.0 / 3.0;
    with_transitions(5, a)
}

fn bits(a: &DMatrix<f64>) -> Vec<u64> {
    a.iter().map(|x| x.to_bits()).collect()
}

/// Model → message → CDR → message → model, the same model bit for bit.
fn round_trip(model: &Model) -> HsmmModel {
    let msg = HsmmModel::from(model);
    let back: HsmmModel = from_cdr(&to_cdr(&msg).unwrap()).unwrap();
    assert_eq!(back, msg);
    let again = convert(&back).unwrap();
    assert_eq!(bits(&again.transitions), bits(&model.transitions));
    assert_eq!(&again, model);
    msg
}

#[test]
fn round_trip_with_branches_and_a_terminal_state_inside() {
    let msg = round_trip(&branching());
    assert_eq!(msg.transition_from, [0, 0, 1, 2, 2]);
    assert_eq!(msg.transition_to, [1, 2, 3, 3, 4]);
    assert_eq!(
        msg.transition_probabilities,
        [0.1, 0.9, 1.0, 1.0 / 3.0, 2.0 / 3.0]
    );
}

#[test]
fn round_trip_of_one_state_and_of_chains() {
    // K = 1: one terminal state, no entry at all.
    let one = chain_model(1, &LEFT);
    let msg = round_trip(&one);
    assert!(msg.transition_from.is_empty() && msg.transition_probabilities.is_empty());
    for k in [2, 14, 60] {
        let msg = round_trip(&chain_model(k, &LEFT));
        assert_eq!(msg.transition_from.len(), k - 1);
    }
}

#[test]
fn the_message_carries_only_the_non_zero_entries() {
    // 16 bytes per non-zero entry (two u32 and an f64) against 8·K² dense.
    let model = chain_model(60, &LEFT);
    let msg = HsmmModel::from(&model);
    let bytes = to_cdr(&msg).unwrap().len();
    let mut emptied = msg.clone();
    emptied.transition_from.clear();
    emptied.transition_to.clear();
    emptied.transition_probabilities.clear();
    let without = to_cdr(&emptied).unwrap().len();
    // 59 entries: 2·(4·59) + 8·59, plus the padding that aligns the doubles of
    // this and of the next field to 8 (≤ 4 each).
    let extra = bytes - without;
    assert!((16 * 59..=16 * 59 + 8).contains(&extra), "{extra}");
}

/// A valid message of `branching()` with `edit` applied.
fn edited(edit: impl FnOnce(&mut HsmmModel)) -> HsmmModel {
    let mut msg = HsmmModel::from(&branching());
    edit(&mut msg);
    msg
}

#[test]
fn an_index_not_below_k_is_refused_naming_the_entry() {
    for (field, edit) in [
        (
            "transition_to",
            Box::new(|m: &mut HsmmModel| m.transition_to[4] = 5) as Box<dyn FnOnce(&mut _)>,
        ),
        (
            "transition_from",
            Box::new(|m: &mut HsmmModel| m.transition_from[4] = 5),
        ),
        (
            "transition_to",
            Box::new(|m: &mut HsmmModel| m.transition_to[1] = u32::MAX),
        ),
    ] {
        let err = convert(&edited(edit)).unwrap_err();
        match &err {
            ConvertError::TransitionIndex { field: f, k: 5, .. } => assert_eq!(*f, field),
            other => panic!("{field}: {other:?}"),
        }
        let text = err.to_string();
        assert!(text.contains(field) && text.contains("K = 5"), "{text}");
    }
    let text = convert(&edited(|m| m.transition_to[4] = 5))
        .unwrap_err()
        .to_string();
    assert!(
        text.starts_with("transition_to[4] is 5, not a state"),
        "{text}"
    );
}

#[test]
fn a_duplicate_pair_is_refused() {
    // (2, 3) twice, probabilities still summing to 1 for row 2.
    let msg = edited(|m| {
        m.transition_to[4] = 3;
    });
    let err = convert(&msg).unwrap_err();
    assert_eq!(
        err,
        ConvertError::TransitionOrder {
            index: 4,
            from: 2,
            to: 3,
            prev_from: 2,
            prev_to: 3
        }
    );
    let text = err.to_string();
    assert!(
        text.contains("[4]") && text.contains("the same pair as"),
        "{text}"
    );
}

#[test]
fn unsorted_pairs_are_refused() {
    // Columns out of order within row 0.
    let swapped = edited(|m| {
        m.transition_to.swap(0, 1);
        m.transition_probabilities.swap(0, 1);
    });
    assert!(matches!(
        convert(&swapped),
        Err(ConvertError::TransitionOrder {
            index: 1,
            from: 0,
            to: 1,
            prev_from: 0,
            prev_to: 2
        })
    ));
    // Rows out of order (the same entries, rows 1 and 2 exchanged).
    let rows = edited(|m| {
        m.transition_from = vec![0, 0, 2, 2, 1];
        m.transition_to = vec![1, 2, 3, 4, 3];
        m.transition_probabilities = vec![0.1, 0.9, 1.0 / 3.0, 2.0 / 3.0, 1.0];
    });
    let err = convert(&rows).unwrap_err();
    assert!(
        matches!(
            err,
            ConvertError::TransitionOrder {
                index: 4,
                from: 1,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("not after (2, 4)"), "{err}");
}

#[test]
fn lengths_that_differ_are_refused() {
    let err = convert(&edited(|m| {
        m.transition_to.pop();
    }))
    .unwrap_err();
    assert!(
        matches!(
            err,
            ConvertError::Length {
                field: "transition_to",
                expected: 5,
                found: 4,
                ..
            }
        ),
        "{err:?}"
    );
    let err = convert(&edited(|m| m.transition_probabilities.push(1.0))).unwrap_err();
    assert!(
        matches!(
            err,
            ConvertError::Length {
                field: "transition_probabilities",
                expected: 5,
                found: 6,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(
        err.to_string().contains("the length of transition_from"),
        "{err}"
    );
    // transition_from itself shorter: the others are then "too long".
    let err = convert(&edited(|m| {
        m.transition_from.pop();
    }))
    .unwrap_err();
    assert!(matches!(
        err,
        ConvertError::Length {
            field: "transition_to",
            expected: 4,
            found: 5,
            ..
        }
    ));
}

#[test]
fn a_probability_that_is_zero_nan_or_above_one_is_refused() {
    for bad in [0.0, -0.0, -0.5, f64::NAN, f64::INFINITY, 1.5, 1.0 + 2e-6] {
        let err = convert(&edited(|m| m.transition_probabilities[2] = bad)).unwrap_err();
        match err {
            ConvertError::TransitionProbability { index: 2, value } => {
                assert_eq!(value.to_bits(), bad.to_bits())
            }
            other => panic!("{bad}: {other:?}"),
        }
    }
    let text = convert(&edited(|m| m.transition_probabilities[0] = f64::NAN))
        .unwrap_err()
        .to_string();
    assert!(
        text.contains("transition_probabilities[0] is NaN"),
        "{text}"
    );
    // Within Model::validate's tolerance of 1, as a model file may have it.
    let mut model = chain_model(3, &LEFT);
    model.transitions[(0, 1)] = 1.0 + 5e-7;
    assert!(convert(&HsmmModel::from(&model)).is_ok());
}

#[test]
fn a_row_that_does_not_sum_to_one_is_refused() {
    // Row 0 (entries 0..=1) sums to 0.8.
    let err = convert(&edited(|m| m.transition_probabilities[1] = 0.7)).unwrap_err();
    assert!(
        matches!(
            err,
            ConvertError::TransitionRowSum {
                state: 0,
                first: 0,
                last: 1,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("state 0"), "{err}");
    // The last row (entries 3..=4) too.
    let err = convert(&edited(|m| m.transition_probabilities[4] = 0.5)).unwrap_err();
    assert!(
        matches!(
            err,
            ConvertError::TransitionRowSum {
                state: 2,
                first: 3,
                last: 4,
                ..
            }
        ),
        "{err:?}"
    );
    // A single entry below 1.
    let err = convert(&edited(|m| m.transition_probabilities[2] = 0.999)).unwrap_err();
    assert!(matches!(
        err,
        ConvertError::TransitionRowSum {
            state: 1,
            first: 2,
            last: 2,
            ..
        }
    ));
    // Off by less than the tolerance (1e-6): accepted, as today.
    assert!(convert(&edited(|m| m.transition_probabilities[2] = 1.0 - 5e-7)).is_ok());
}

#[test]
fn more_entries_than_k_squared_are_refused_first() {
    // K = 5: 26 entries, with bad indices, an unsorted order and mismatched
    // lengths; the count is refused before any of them is looked at.
    let msg = edited(|m| {
        m.transition_from = vec![9; 26];
        m.transition_to = vec![0; 26];
        m.transition_probabilities = vec![0.5; 3];
    });
    assert_eq!(
        convert(&msg),
        Err(ConvertError::TooLarge {
            field: "transition_from",
            len: 26,
            max: 25
        })
    );
    // K = 1 admits at most one entry (which then is a self-transition).
    let mut one = HsmmModel::from(&chain_model(1, &LEFT));
    one.transition_from = vec![0, 0];
    one.transition_to = vec![0, 0];
    one.transition_probabilities = vec![0.5, 0.5];
    assert!(matches!(
        convert(&one),
        Err(ConvertError::TooLarge { max: 1, .. })
    ));
    one.transition_from.pop();
    one.transition_to.pop();
    one.transition_probabilities = vec![1.0];
    assert_eq!(
        convert(&one),
        Err(ConvertError::Invalid(ModelError::SelfTransition {
            state: 0
        }))
    );
}

#[test]
fn a_state_with_no_entry_must_be_an_end_state() {
    // Drop row 1's entry: state 1 becomes terminal, but its τ is 0.
    let msg = edited(|m| {
        m.transition_from.remove(2);
        m.transition_to.remove(2);
        m.transition_probabilities.remove(2);
    });
    assert_eq!(
        convert(&msg),
        Err(ConvertError::Invalid(ModelError::TerminalMustEnd {
            state: 1,
            value: 0.0
        }))
    );
}

/// A random model: every state goes to a random subset of the others (empty:
/// terminal), with random weights.
fn random_model() -> impl Strategy<Value = Model> {
    (1usize..40).prop_flat_map(|k| {
        prop::collection::vec(prop::collection::vec((0..k, 1u32..1000), 0..4), k).prop_map(
            move |rows| {
                let mut a = DMatrix::zeros(k, k);
                for (i, row) in rows.iter().enumerate() {
                    let targets: Vec<(usize, u32)> =
                        row.iter().copied().filter(|&(j, _)| j != i).collect();
                    let total: u32 = targets.iter().map(|&(_, w)| w).sum();
                    for &(j, w) in &targets {
                        a[(i, j)] += f64::from(w) / f64::from(total);
                    }
                }
                // A pair drawn twice summed its shares; renormalise exactly as a
                // learner would (count / row total), row by row.
                for i in 0..k {
                    let s: f64 = a.row(i).iter().sum();
                    if s > 0.0 {
                        for j in 0..k {
                            a[(i, j)] /= s;
                        }
                    }
                }
                with_transitions(k, a)
            },
        )
    })
}

proptest! {
    /// Any model survives model → message → CDR → message → model, bit for bit,
    /// and the message lists exactly its non-zero entries, sorted.
    #[test]
    fn any_transition_graph_round_trips(model in random_model()) {
        prop_assume!(model.validate().is_ok());
        let msg = round_trip(&model);
        let k = model.state_count();
        let nonzero = model.transitions.iter().filter(|&&x| x != 0.0).count();
        prop_assert_eq!(msg.transition_from.len(), nonzero);
        let pairs: Vec<(u32, u32)> =
            msg.transition_from.iter().copied().zip(msg.transition_to.iter().copied()).collect();
        prop_assert!(pairs.windows(2).all(|w| w[0] < w[1]));
        prop_assert!(pairs.iter().all(|&(i, j)| (i as usize) < k && (j as usize) < k));
    }

    /// Swapping two entries is refused (as out of order, or as a row that ends
    /// early and so does not sum to 1), and so is an index pushed to `K` or
    /// beyond, naming that entry: never a panic, never a silently reordered model.
    #[test]
    fn corrupted_entries_are_refused(model in random_model(), pick: prop::sample::Index,
                                     other: prop::sample::Index, shift in 1u32..10_000) {
        prop_assume!(model.validate().is_ok());
        let msg = HsmmModel::from(&model);
        let n = msg.transition_from.len();
        prop_assume!(n >= 2);
        let (a, b) = (pick.index(n), other.index(n));
        prop_assume!(a != b);
        let mut swapped = msg.clone();
        swapped.transition_from.swap(a, b);
        swapped.transition_to.swap(a, b);
        swapped.transition_probabilities.swap(a, b);
        let swap_refused = matches!(
            convert(&swapped),
            Err(ConvertError::TransitionOrder { .. } | ConvertError::TransitionRowSum { .. })
        );
        prop_assert!(swap_refused);
        let mut out_of_range = msg.clone();
        out_of_range.transition_to[a] = (model.state_count() as u32).saturating_add(shift - 1);
        let index_refused =
            matches!(convert(&out_of_range), Err(ConvertError::TransitionIndex { index, .. }) if index == a);
        prop_assert!(index_refused);
    }
}

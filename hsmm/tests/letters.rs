//! Planar letters in cm learned with no `--lambda`/`--gamma` (issue 19): 5–20
//! states per letter, and reproductions whose shape is within 5 % of the letter's
//! size. An open letter ("C") and a closed one ("O", its end where it began), five
//! demonstrations each, seed 1 of `tests/world/letters.py`:
//!
//!     python -m world.letters --seed 1 --letter C --count 5 --out hsmm/tests/data/letters_C_seed1.json
//!     python -m world.letters --seed 1 --letter O --count 5 --out hsmm/tests/data/letters_O_seed1.json
//!
//! The shape error is that of `research/letters/shape.py`: both ways between the
//! reproduction and the mean demonstrated path (each demonstration thinned to
//! points 0.05 cm apart, resampled evenly in arc length, averaged), the larger of
//! the two mean nearest-point distances, over the diagonal of the path's bounding
//! box. Reproductions: `hsmm reproduce --sequence` from every demonstration's first
//! sample to the end state most demonstrations ended in; for the closed letter
//! begun in its start state (`--start-state`: one sample at the shared pose cannot
//! tell the start from the end).

mod common;

use std::path::{Path, PathBuf};

use serde_json::Value;

type P = [f64; 2];

use common::hsmm_ok as hsmm;

fn fixture(letter: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/data/letters_{letter}_seed1.json"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hsmm-letters-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn points(v: &Value) -> Vec<P> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| [x[0].as_f64().unwrap(), x[1].as_f64().unwrap()])
        .collect()
}

fn dist(a: P, b: P) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The points each at least `step` from the last one kept, and the last point.
fn thin(path: &[P], step: f64) -> Vec<P> {
    let mut kept = vec![path[0]];
    for &p in &path[1..] {
        if dist(p, *kept.last().unwrap()) >= step {
            kept.push(p);
        }
    }
    let last = *path.last().unwrap();
    if dist(last, *kept.last().unwrap()) > 0.0 {
        kept.push(last);
    }
    kept
}

/// `n` points evenly spaced in arc length along the polyline.
fn resample(path: &[P], n: usize) -> Vec<P> {
    let mut s = vec![0.0];
    for w in path.windows(2) {
        s.push(s.last().unwrap() + dist(w[0], w[1]));
    }
    let total = *s.last().unwrap();
    let mut j = 0;
    (0..n)
        .map(|k| {
            let u = total * k as f64 / (n - 1) as f64;
            while j + 2 < s.len() && s[j + 1] < u {
                j += 1;
            }
            let t = if s[j + 1] > s[j] {
                ((u - s[j]) / (s[j + 1] - s[j])).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (a, b) = (path[j], path[j + 1]);
            [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
        })
        .collect()
}

fn mean_path(demos: &[Vec<P>]) -> Vec<P> {
    let paths: Vec<Vec<P>> = demos
        .iter()
        .map(|d| resample(&thin(d, 0.05), 400))
        .collect();
    (0..400)
        .map(|k| {
            let n = paths.len() as f64;
            [
                paths.iter().map(|p| p[k][0]).sum::<f64>() / n,
                paths.iter().map(|p| p[k][1]).sum::<f64>() / n,
            ]
        })
        .collect()
}

fn size(path: &[P]) -> f64 {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in path {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    dist(lo, hi)
}

/// Mean distance from each point of `a` to the nearest of `b`.
fn mean_nearest(a: &[P], b: &[P]) -> f64 {
    a.iter()
        .map(|&p| b.iter().map(|&q| dist(p, q)).fold(f64::INFINITY, f64::min))
        .sum::<f64>()
        / a.len() as f64
}

/// Shape error of `x` against `path`, % of the path's size.
fn shape_error(x: &[P], path: &[P]) -> f64 {
    let dense = resample(path, 4000);
    100.0 * mean_nearest(x, &dense).max(mean_nearest(&dense, x)) / size(path)
}

/// Learns `letter` with `flags` (no λ, γ), reproduces from every demonstration's
/// first sample; returns K and each reproduction's (shape error %, end error %).
fn reproductions(letter: &str, flags: &[&str], known_start: bool) -> (usize, Vec<(f64, f64)>) {
    let demos_path = fixture(letter);
    let file: Value = serde_json::from_str(&std::fs::read_to_string(&demos_path).unwrap()).unwrap();
    let demos: Vec<Vec<P>> = file["demonstrations"]
        .as_array()
        .unwrap()
        .iter()
        .map(points)
        .collect();
    let model_path = scratch(&format!("model_{letter}.json"));
    let mut args = vec!["learn", "--demos", demos_path.to_str().unwrap()];
    args.extend_from_slice(flags);
    args.extend_from_slice(&["--out", model_path.to_str().unwrap()]);
    hsmm(&args);
    let model: Value =
        serde_json::from_str(&std::fs::read_to_string(&model_path).unwrap()).unwrap();
    let counts = |key: &str| -> Vec<u64> {
        model[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_u64().unwrap())
            .collect()
    };
    let argmax = |c: &[u64]| {
        (0..c.len())
            .max_by_key(|&i| (c[i], usize::MAX - i))
            .unwrap()
    };
    let k = model["priors"].as_array().unwrap().len();
    let goal = argmax(&counts("end_counts")).to_string();
    let begin = argmax(&counts("start_counts")).to_string();
    let path = mean_path(&demos);
    let n = demos.len() as f64;
    let end = [
        demos.iter().map(|d| d.last().unwrap()[0]).sum::<f64>() / n,
        demos.iter().map(|d| d.last().unwrap()[1]).sum::<f64>() / n,
    ];
    let errors = demos
        .iter()
        .map(|d| {
            let (x, y) = (format!("{:.17e}", d[0][0]), format!("{:.17e}", d[0][1]));
            let mut args = vec![
                "reproduce",
                model_path.to_str().unwrap(),
                "--steps",
                "400",
                "--start",
                &x,
                &y,
                "--r",
                "1e-4",
                "--sequence",
                "--goal-state",
                &goal,
            ];
            if known_start {
                args.extend_from_slice(&["--start-state", &begin]);
            }
            let out: Value = serde_json::from_str(&hsmm(&args)).unwrap();
            let xs = points(&out["positions"]);
            let e = 100.0 * dist(*xs.last().unwrap(), end) / size(&path);
            (shape_error(&xs, &path), e)
        })
        .collect();
    (k, errors)
}

fn check(letter: &str, flags: &[&str], known_start: bool) {
    let (k, errors) = reproductions(letter, flags, known_start);
    eprintln!("{letter}: K = {k}, (shape %, end %) from each start: {errors:.2?}");
    assert!((5..=20).contains(&k), "{letter}: K = {k}");
    for (n, (shape, end)) in errors.iter().enumerate() {
        assert!(
            *shape <= 5.0,
            "{letter}, from demonstration {n}: shape error {shape:.2} %"
        );
        assert!(
            *end <= 5.0,
            "{letter}, from demonstration {n}: end {end:.2} % away"
        );
    }
}

#[test]
fn an_open_letter_learned_with_no_flags_is_reproduced_within_5_percent() {
    check("C", &[], false);
}

#[test]
fn a_closed_letter_learned_rest_aware_is_reproduced_from_its_start_state() {
    check("O", &["--rest-lambda", "auto", "--rest-merge"], true);
}

#[test]
fn the_shape_error_sees_a_reproduction_that_never_leaves_the_start() {
    // An "O" that stays where it began: its end is right (the letter is closed),
    // its shape is not.
    let file: Value =
        serde_json::from_str(&std::fs::read_to_string(fixture("O")).unwrap()).unwrap();
    let demos: Vec<Vec<P>> = file["demonstrations"]
        .as_array()
        .unwrap()
        .iter()
        .map(points)
        .collect();
    let path = mean_path(&demos);
    let still = vec![demos[0][0]; 400];
    assert!(shape_error(&still, &path) > 20.0);
    assert!(shape_error(&path, &path) < 1.0);
}

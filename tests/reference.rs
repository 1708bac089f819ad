//! The CPU backend against independent f64 implementations, through the release binary.
//!
//! Where the reference tracks (MRSE < 10) the values must agree to a relative 1e-7. A run with
//! MRSE >= 10 rad is an arm whirling out of control: chaotic, so last-bit differences between
//! implementations decide whether it crosses the divergence bound before T. There both must
//! call it failed (diverged, or MRSE >= 10), and the test counts how many such runs it met.

mod common;
use common::*;

/// MRSE from which a run is a failed, chaotic whirl.
const FAILED: f64 = 10.0;

fn check_file(name: &str) -> (usize, usize) {
    let (r, cases) = evaluate_reference(name, &["--backend", "cpu"]);
    let mut checked = 0;
    let mut whirls = 0;
    assert_eq!(cases.len(), 4, "start x alpha1 combinations");
    for c in &cases {
        let (start, a) = (&c.start, c.alpha1);
        for (i, (g, w)) in c.got.iter().zip(&c.want).enumerate() {
            let gains = r.gains[i];
            assert!(!g.is_nan());
            match w {
                None => {
                    assert!(
                        *g >= FAILED,
                        "{start} a={a} {gains:?}: want diverged, got {g}"
                    );
                    whirls += usize::from(g.is_finite());
                }
                Some(w) if *w >= FAILED => {
                    assert!(
                        *g >= FAILED,
                        "{start} a={a} {gains:?}: want failed, got {g}"
                    );
                    whirls += usize::from(g.is_infinite() || ((g - w) / w).abs() > 1e-7);
                }
                Some(w) => {
                    let rel = ((g - w) / w).abs();
                    assert!(
                        rel <= 1e-7,
                        "{start} a={a} {gains:?}: got {g}, want {w} (rel {rel:e})"
                    );
                }
            }
            checked += 1;
        }
    }
    eprintln!("{name}: {checked} values checked, {whirls} chaotic whirls");
    (checked, whirls)
}

/// The eight gain sets of tests/data/mrse_reference.json: f64 values computed outside this
/// project by an independent implementation (NumPy, classic RK4; the file's `about`).
#[test]
fn shared_reference_values() {
    // Every value of the shared file agrees, diverged runs included.
    assert_eq!(check_file("mrse_reference.json"), (32, 0));
}

/// 64 more gain sets, about 40 % of them diverging at alpha1 = 5, from benches/peers/numpy_rise.py.
#[test]
fn numpy_reference_values() {
    let (checked, whirls) = check_file("mrse_numpy.json");
    assert_eq!(checked, 256);
    assert!(whirls <= 8, "{whirls} whirls");
}

//! The discrete models against closed-form truth: partial-fraction step responses, DC gains,
//! and the exact ZOH of a double integrator.

use nalgebra::{DMatrix, DVector};
use vestibular::{zoh, Perception, Preset, TransferFunction};

/// Roots of a polynomial (descending coefficients) as eigenvalues of its companion matrix;
/// every vestibular denominator has real, distinct roots.
fn real_roots(p: &[f64]) -> Vec<f64> {
    let n = p.len() - 1;
    let mut c = DMatrix::zeros(n, n);
    for j in 0..n {
        c[(0, j)] = -p[j + 1] / p[0];
    }
    for i in 1..n {
        c[(i, i - 1)] = 1.0;
    }
    let eig = c.complex_eigenvalues();
    eig.iter()
        .map(|z| {
            assert!(z.im.abs() < 1e-9, "complex root {z}");
            z.re
        })
        .collect()
}

fn horner(p: &[f64], s: f64) -> f64 {
    p.iter().fold(0.0, |a, c| a * s + c)
}

fn dpoly(p: &[f64]) -> Vec<f64> {
    let n = p.len() - 1;
    p.iter()
        .take(n)
        .enumerate()
        .map(|(i, c)| c * (n - i) as f64)
        .collect()
}

/// Unit-step response by residues of N(s)/(s D(s)) — independent of any realisation.
fn analytic_step(tf: &TransferFunction, t: f64) -> f64 {
    let sden = TransferFunction::poly_mul(&tf.den, &[1.0, 0.0]);
    let d1 = dpoly(&sden);
    let mut poles = real_roots(&tf.den);
    poles.push(0.0);
    poles
        .iter()
        .map(|&p| horner(&tf.num, p) / horner(&d1, p) * (p * t).exp())
        .sum()
}

fn simulated_step(tf: &TransferFunction, ts: f64, n: usize) -> Vec<f64> {
    let d = tf.realize().unwrap().discretize(ts).unwrap();
    let mut x = DVector::zeros(d.a.nrows());
    (0..n).map(|_| d.step_siso(&mut x, 1.0)).collect()
}

#[test]
fn otolith_dc_gain_is_g_for_both_presets() {
    for p in [Preset::ReymondKemeny, Preset::TelbanCardullo] {
        let tf = p.model().otolith.transfer_function();
        assert!((tf.dc_gain() - 0.4).abs() < 1e-15);
        // the realisation has the same steady state: -C A⁻¹ B + D
        let ss = tf.realize().unwrap();
        let x = ss.steady_state(&DVector::from_element(1, 1.0)).unwrap();
        let y = (&ss.c * x)[(0, 0)] + ss.d[(0, 0)];
        assert!((y - 0.4).abs() < 1e-12, "{p:?}: {y}");
    }
}

#[test]
fn step_responses_match_partial_fractions_to_1e9() {
    let ts = 0.01;
    for p in [Preset::ReymondKemeny, Preset::TelbanCardullo] {
        let m = p.model();
        let mut tfs = vec![m.otolith.transfer_function()];
        tfs.extend(m.canals.iter().map(|c| c.transfer_function()));
        for tf in tfs {
            let sim = simulated_step(&tf, ts, 3000);
            for (k, y) in sim.iter().enumerate() {
                let truth = analytic_step(&tf, k as f64 * ts);
                assert!((y - truth).abs() < 1e-9, "{p:?} k={k}: {y} vs {truth}");
            }
        }
    }
}

#[test]
fn constant_angular_rate_is_perceived_as_zero_in_steady_state() {
    for preset in [Preset::ReymondKemeny, Preset::TelbanCardullo] {
        let mut per = Perception::new(&preset.model(), 0.1).unwrap();
        let w = [0.3, -0.2, 0.5];
        let mut last = ([0.0; 3], [0.0; 3]);
        // 3000 s: many times the 80 s adaptation constant
        for _ in 0..30_000 {
            last = per.step([0.0; 3], w);
        }
        for axis in 0..3 {
            assert!(
                last.1[axis].abs() < 1e-9,
                "{preset:?} axis {axis}: {}",
                last.1[axis]
            );
        }
        // and it was perceived at first: the canal is a high-pass, not a zero
        let mut fresh = Perception::new(&preset.model(), 0.1).unwrap();
        fresh.step([0.0; 3], w);
        let (_, w_hat) = fresh.step([0.0; 3], w);
        assert!(w_hat[2] > 0.1, "{preset:?}: onset perceived {}", w_hat[2]);
    }
}

#[test]
fn settled_filters_perceive_a_constant_input_without_transient() {
    let mut per = Perception::new(&Preset::ReymondKemeny.model(), 0.01).unwrap();
    per.settle([1.0, -2.0, 0.5], [0.1, 0.0, 0.0]);
    for _ in 0..100 {
        let (f, w) = per.step([1.0, -2.0, 0.5], [0.1, 0.0, 0.0]);
        assert!((f[0] - 0.4).abs() < 1e-12 && (f[1] + 0.8).abs() < 1e-12);
        assert!(w[0].abs() < 1e-12);
    }
}

#[test]
fn zoh_of_double_integrator_is_exact() {
    for ts in [0.01, 0.1, 0.15, 0.2, 1.3] {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let (ad, bd) = zoh(&a, &b, ts).unwrap();
        let ad_true = DMatrix::from_row_slice(2, 2, &[1.0, ts, 0.0, 1.0]);
        let bd_true = DMatrix::from_row_slice(2, 1, &[ts * ts / 2.0, ts]);
        assert!((ad - ad_true).amax() < 1e-15 * (1.0 + ts));
        assert!((bd - bd_true).amax() < 1e-15 * (1.0 + ts * ts));
    }
}

#[test]
fn realisation_has_the_papers_otolith_form() {
    // eq. (9): A = [-T3 1; -T4 0], B = [T1; T2]
    let o = Preset::ReymondKemeny.model().otolith;
    let ss = o.transfer_function().realize().unwrap();
    let (tl, ts, ta, g) = (o.tau_long_s, o.tau_short_s, o.tau_a_s, o.gain);
    let t1 = g * ta / (tl * ts);
    let t2 = g / (tl * ts);
    let t3 = (tl + ts) / (tl * ts);
    let t4 = 1.0 / (tl * ts);
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12 * b.abs().max(1.0);
    assert!(close(ss.a[(0, 0)], -t3) && close(ss.a[(1, 0)], -t4));
    assert!(close(ss.a[(0, 1)], 1.0) && close(ss.a[(1, 1)], 0.0));
    assert!(close(ss.b[(0, 0)], t1) && close(ss.b[(1, 0)], t2));
}

#[test]
fn bad_sample_time_and_improper_tf_are_errors() {
    let tf = TransferFunction::new(vec![1.0, 0.0, 0.0], vec![1.0, 1.0]);
    assert!(tf.realize().is_err());
    let ok = TransferFunction::new(vec![1.0], vec![1.0, 1.0])
        .realize()
        .unwrap();
    assert!(ok.discretize(0.0).is_err());
    assert!(ok.discretize(f64::NAN).is_err());
}

//! The ideal plant's unmodelled lag: 0 (exact) or at least 0.1 ms. A lag in between (down to
//! denormals, `--plant-lag 1e-300`) used to pass validation and turn the plant's discretisation
//! into NaN, so a run printed NaN RMSE; it is refused naming the field, the value and the fix,
//! and the smallest accepted lag runs with finite outputs within a millimetre of the exact
//! plant's.

use cueing::plant::IdealPlant;
use cueing::{CueingConfig, CueingError};
use scenario::VehicleTrace;

fn with_lag(lag: f64) -> CueingConfig {
    CueingConfig {
        plant_lag_s: lag,
        ..CueingConfig::default()
    }
}

/// One second at 100 Hz of a 2 m/s² surge after 0.2 s at rest.
fn surge() -> VehicleTrace {
    let n = 101;
    let mut t = VehicleTrace::still(n, 0.01);
    for (k, f) in t.specific_force_mps2.iter_mut().enumerate() {
        if k >= 20 {
            f[0] = 2.0;
        }
    }
    t
}

#[test]
fn a_lag_between_zero_and_a_tenth_of_a_millisecond_is_refused_naming_field_value_and_fix() {
    for lag in [1e-300, 4.9e-324, 1e-10, 9.99e-5] {
        let e = with_lag(lag).validate().expect_err("refused");
        let CueingError::Config {
            field,
            problem,
            fix,
        } = &e
        else {
            panic!("not a config error: {e}")
        };
        assert_eq!(field, "plant_lag_s");
        assert!(problem.contains(&format!("{lag:e}")), "{problem}");
        assert!(problem.contains("0.0001"), "{problem}");
        assert!(fix.contains("0 for an exact plant"), "{fix}");
        // a run refuses it too, before any NaN
        let run = cueing::run(&surge(), &with_lag(lag), &mut |_, _| {});
        assert!(run.is_err(), "lag {lag:e} ran");
    }
}

#[test]
fn zero_and_lags_from_a_tenth_of_a_millisecond_are_accepted() {
    for lag in [0.0, 1e-4, 0.002, 0.1, 10.0] {
        with_lag(lag)
            .validate()
            .unwrap_or_else(|e| panic!("{lag}: {e}"));
    }
    // negative, non-finite and huge stay refused by the range table
    for lag in [-1e-4, f64::NAN, f64::INFINITY, 10.5] {
        assert!(with_lag(lag).validate().is_err(), "{lag}");
    }
}

#[test]
fn the_smallest_accepted_lag_discretises_finitely_at_every_sample_rate() {
    // 10 Hz to 1 kHz: the slowest and fastest traces a scenario may have
    for ts in [0.1, 0.01, 0.001] {
        let mut lagged = IdealPlant::new(1e-4, ts).unwrap();
        let mut exact = IdealPlant::new(0.0, ts).unwrap();
        for k in 0..50 {
            let a = lagged.step(&[1.0; 8]);
            let b = exact.step(&[1.0; 8]);
            for d in 0..8 {
                assert!(
                    a.pos[d].is_finite() && a.vel[d].is_finite() && a.acc[d].is_finite(),
                    "ts {ts} step {k}: {a:?}"
                );
                // a first-order lag of τ trails the exact integrator's velocity by at most
                // τ·u and its position by at most τ·u·t
                let t = k as f64 * ts;
                assert!(
                    (a.vel[d] - b.vel[d]).abs() <= 1e-4 + 1e-12,
                    "ts {ts} step {k}"
                );
                assert!(
                    (a.pos[d] - b.pos[d]).abs() <= 1e-4 * t + 1e-12,
                    "ts {ts} step {k}"
                );
            }
        }
    }
}

#[test]
fn a_run_on_the_smallest_accepted_lag_is_finite_and_within_a_millimetre_of_the_exact_plant() {
    let exact = cueing::run(&surge(), &with_lag(0.0), &mut |_, _| {}).unwrap();
    let lagged = cueing::run(&surge(), &with_lag(1e-4), &mut |_, _| {}).unwrap();
    assert_eq!(exact.ticks.len(), lagged.ticks.len());
    // the MPC's feedback sees the lag's 0.1 mm: within a millimetre of the exact plant
    for (a, b) in exact.ticks.iter().zip(&lagged.ticks) {
        for d in 0..8 {
            assert!(b.platform.pos[d].is_finite(), "t {} s", b.t_s);
            assert!(
                (a.platform.pos[d] - b.platform.pos[d]).abs() < 1e-3,
                "t {} s DOF {d}: {} vs {}",
                b.t_s,
                a.platform.pos[d],
                b.platform.pos[d]
            );
        }
    }
}

//! Signal statistics used in summaries and studies.

/// Root-mean-square of `a − b`.
pub fn rmse(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return 0.0;
    }
    (a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / n as f64).sqrt()
}

/// Largest |a − b|.
pub fn max_abs_error(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Pearson correlation; `None` when either signal is constant.
pub fn correlation(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len().min(b.len());
    if n < 2 {
        return None;
    }
    let ma = a[..n].iter().sum::<f64>() / n as f64;
    let mb = b[..n].iter().sum::<f64>() / n as f64;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (da, db) = (a[i] - ma, b[i] - mb);
        sab += da * db;
        saa += da * da;
        sbb += db * db;
    }
    if saa <= 1e-24 * n as f64 || sbb <= 1e-24 * n as f64 {
        return None;
    }
    Some(sab / (saa * sbb).sqrt())
}

/// Median, 99th percentile and maximum (nearest-rank percentiles).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Percentiles {
    pub median: f64,
    pub p99: f64,
    pub max: f64,
}

impl Percentiles {
    pub fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Self::default();
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Self {
            median: rank(0.5),
            p99: rank(0.99),
            max: *v.last().unwrap(),
        }
    }

    pub fn scaled(self, k: f64) -> Self {
        Self {
            median: self.median * k,
            p99: self.p99 * k,
            max: self.max * k,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correlation_of_a_signal_with_its_affine_image_is_one() {
        let a: Vec<f64> = (0..100).map(|i| (i as f64 * 0.1).sin()).collect();
        let b: Vec<f64> = a.iter().map(|x| 3.0 * x - 1.0).collect();
        assert!((correlation(&a, &b).unwrap() - 1.0).abs() < 1e-12);
        let c: Vec<f64> = a.iter().map(|x| -x).collect();
        assert!((correlation(&a, &c).unwrap() + 1.0).abs() < 1e-12);
        assert!(correlation(&a, &vec![2.0; 100]).is_none());
    }

    #[test]
    fn rmse_of_constant_offset_is_the_offset() {
        let a = vec![1.0; 10];
        let b = vec![1.5; 10];
        assert!((rmse(&a, &b) - 0.5).abs() < 1e-15);
        assert!((max_abs_error(&a, &b) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn percentiles_by_nearest_rank() {
        let v: Vec<f64> = (1..=200).map(f64::from).collect();
        let p = Percentiles::of(&v);
        assert_eq!((p.median, p.p99, p.max), (100.0, 198.0, 200.0));
    }
}

//! Small statistics for timing reports: percentiles of durations, medians, and the least-squares
//! slope of a log-log fit.

use std::time::Duration;

/// Mean, median, 99th percentile and maximum of a set of durations, in microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timing {
    /// Number of samples.
    pub count: usize,
    /// Mean (µs).
    pub mean_us: f64,
    /// Median (µs).
    pub p50_us: f64,
    /// 99th percentile (µs).
    pub p99_us: f64,
    /// Maximum (µs).
    pub max_us: f64,
}

impl Timing {
    /// The statistics of `samples` (nearest-rank percentiles, as
    /// [`denmpc::closed_loop::ClosedLoop::summary`]); all zero for no samples.
    pub fn of(samples: &[Duration]) -> Self {
        let mut us: Vec<f64> = samples.iter().map(|d| d.as_secs_f64() * 1e6).collect();
        Self::of_us(&mut us)
    }

    /// The statistics of samples in microseconds (sorted in place).
    pub fn of_us(us: &mut [f64]) -> Self {
        if us.is_empty() {
            return Self::default();
        }
        us.sort_unstable_by(f64::total_cmp);
        let pick = |q: f64| us[((us.len() - 1) as f64 * q).round() as usize];
        Self {
            count: us.len(),
            mean_us: us.iter().sum::<f64>() / us.len() as f64,
            p50_us: pick(0.5),
            p99_us: pick(0.99),
            max_us: us[us.len() - 1],
        }
    }
}

/// Median of `v` (mean of the two middle values for an even count; NaN for none). Non-finite
/// values sort last.
pub fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_unstable_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Median of integers (rounded down for an even count).
pub fn median_usize(v: &[usize]) -> usize {
    if v.is_empty() {
        return 0;
    }
    let mut s = v.to_vec();
    s.sort_unstable();
    s[(s.len() - 1) / 2]
}

/// The growth exponent `b` of `y ≈ a x^b`: the least-squares slope of `ln y` over `ln x` for the
/// points with positive, finite coordinates (NaN with fewer than two distinct `x`).
pub fn loglog_slope(points: &[(f64, f64)]) -> f64 {
    let logs: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite() && *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    let n = logs.len() as f64;
    if logs.len() < 2 {
        return f64::NAN;
    }
    let mx = logs.iter().map(|p| p.0).sum::<f64>() / n;
    let my = logs.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = logs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = logs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx == 0.0 { f64::NAN } else { sxy / sxx }
}

/// The `q`-quantile (nearest rank, `0 <= q <= 1`) of the finite values of `v`; NaN for none.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_unstable_by(f64::total_cmp);
    s[((s.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize]
}

/// Quantiles `qs` of `v` over a centred window of `window` samples (shorter at the ends), one
/// row per sample: the band of a noisy series such as update times.
pub fn rolling_quantiles(v: &[f64], window: usize, qs: &[f64]) -> Vec<Vec<f64>> {
    let half = window.max(1) / 2;
    let mut out = vec![Vec::with_capacity(v.len()); qs.len()];
    let mut buf: Vec<f64> = Vec::with_capacity(window + 1);
    for k in 0..v.len() {
        let (a, b) = (k.saturating_sub(half), (k + half + 1).min(v.len()));
        buf.clear();
        buf.extend(v[a..b].iter().copied().filter(|x| x.is_finite()));
        buf.sort_unstable_by(f64::total_cmp);
        for (o, &q) in out.iter_mut().zip(qs) {
            o.push(if buf.is_empty() {
                f64::NAN
            } else {
                buf[((buf.len() - 1) as f64 * q).round() as usize]
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_percentiles() {
        let d: Vec<Duration> = (1..=100).map(Duration::from_micros).collect();
        let t = Timing::of(&d);
        assert_eq!(t.count, 100);
        assert!((t.mean_us - 50.5).abs() < 1e-9);
        assert_eq!(t.p50_us, 51.0); // nearest rank of index 49.5 -> 50
        assert_eq!(t.p99_us, 99.0);
        assert_eq!(t.max_us, 100.0);
        assert_eq!(Timing::of(&[]), Timing::default());
    }

    #[test]
    fn rolling_band_ignores_a_spike() {
        let mut v = vec![1.0; 101];
        v[50] = 100.0;
        let band = rolling_quantiles(&v, 21, &[0.1, 0.5, 0.9]);
        assert_eq!(band.len(), 3);
        assert!(
            band[1].iter().all(|&m| m == 1.0),
            "the median ignores one spike"
        );
        assert_eq!(quantile(&v, 1.0), 100.0);
        assert_eq!(quantile(&v, 0.5), 1.0);
        assert!(quantile(&[f64::NAN], 0.5).is_nan());
    }

    #[test]
    fn medians() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
        assert_eq!(median_usize(&[5, 1, 3, 2]), 2);
    }

    #[test]
    fn slope_of_a_power_law() {
        let pts: Vec<(f64, f64)> = [6.0, 28.0, 120.0, 496.0]
            .iter()
            .map(|&x: &f64| (x, 3.0 * x.powf(0.8)))
            .collect();
        assert!((loglog_slope(&pts) - 0.8).abs() < 1e-12);
        assert!(loglog_slope(&[(1.0, 1.0)]).is_nan());
    }
}

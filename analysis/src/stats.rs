//! Statistics over seeds: interquartile mean and bootstrap confidence bands.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Interquartile mean as rliable computes it
/// (`scipy.stats.trim_mean(x, 0.25)`): sort, drop `floor(0.25 n)` values
/// at each end, average the rest. With fewer than 4 values nothing is
/// dropped and it equals the mean. NaN for no values.
pub fn iqm(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.to_vec();
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    let kept = &v[cut..v.len() - cut];
    kept.iter().sum::<f64>() / kept.len() as f64
}

/// Linear-interpolation quantile of sorted values (numpy's default method).
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// One point of a learning curve: the mean over seeds at `frame` and a 95 %
/// bootstrap interval `[lo, hi]`; `n` seeds have an eval at this frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePoint {
    pub frame: f64,
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
}

/// Mean curve over runs with a 95 % percentile-bootstrap band.
///
/// `runs[i]` is run i's `(frames, values)`. Each of `resamples` replicates
/// draws the runs with replacement (one draw for the whole curve, as
/// rliable resamples runs) and takes, at each frame, the mean over the drawn
/// runs that have that frame; the band is the 2.5 and 97.5 percentiles of
/// these means. A fixed `seed` makes the band reproducible.
pub fn bootstrap_curve(runs: &[(&[f64], &[f64])], resamples: usize, seed: u64) -> Vec<CurvePoint> {
    let mut frames: Vec<f64> = runs.iter().flat_map(|(f, _)| f.iter().copied()).collect();
    frames.sort_by(f64::total_cmp);
    frames.dedup();
    // value[i][j]: run i at frames[j], if it has it (last row wins on repeats).
    let table: Vec<Vec<Option<f64>>> = runs
        .iter()
        .map(|(f, v)| {
            let mut row = vec![None; frames.len()];
            for (x, y) in f.iter().zip(v.iter()) {
                if let Ok(j) = frames.binary_search_by(|p| p.total_cmp(x)) {
                    row[j] = Some(*y);
                }
            }
            row
        })
        .collect();
    let mean_of = |idx: &mut dyn Iterator<Item = usize>, j: usize| -> Option<f64> {
        let (mut sum, mut n) = (0.0, 0usize);
        for i in idx {
            if let Some(y) = table[i][j] {
                sum += y;
                n += 1;
            }
        }
        (n > 0).then(|| sum / n as f64)
    };

    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut reps: Vec<Vec<f64>> = vec![Vec::with_capacity(resamples); frames.len()];
    let mut draw = vec![0usize; runs.len()];
    for _ in 0..resamples {
        for d in draw.iter_mut() {
            *d = rng.gen_range(0..runs.len());
        }
        for (j, rep) in reps.iter_mut().enumerate() {
            if let Some(m) = mean_of(&mut draw.iter().copied(), j) {
                rep.push(m);
            }
        }
    }

    frames
        .iter()
        .enumerate()
        .map(|(j, &frame)| {
            let mean = mean_of(&mut (0..runs.len()), j).unwrap_or(f64::NAN);
            let n = table.iter().filter(|row| row[j].is_some()).count();
            let rep = &mut reps[j];
            rep.sort_by(f64::total_cmp);
            let (lo, hi) =
                if rep.is_empty() { (mean, mean) } else { (quantile_sorted(rep, 0.025), quantile_sorted(rep, 0.975)) };
            CurvePoint { frame, mean, lo, hi, n }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_matches_scipy_trim_mean() {
        // scipy.stats.trim_mean(x, 0.25) for these x (cut floor(0.25 n) at each end).
        let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-12, "{a} != {b}");
        close(iqm(&[0.2, 0.4, 0.9]), 0.5);
        close(iqm(&[0.0, 0.5, 0.7, 1.0]), 0.6);
        close(iqm(&[5.0, 1.0, 2.0, 3.0, 100.0]), 10.0 / 3.0);
        close(iqm(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 80.0]), 4.5);
    }

    #[test]
    fn quantile_like_numpy() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile_sorted(&v, 0.5), 2.5);
        assert!((quantile_sorted(&v, 0.025) - 1.075).abs() < 1e-12);
    }

    #[test]
    fn band_contains_mean_and_is_seeded() {
        let f = [0.0, 10.0, 20.0];
        let (a, b, c) = ([0.0, 0.5, 1.0], [0.0, 0.1, 0.6], [0.0, 0.3]);
        let runs: Vec<(&[f64], &[f64])> = vec![(&f, &a), (&f, &b), (&f[..2], &c)];
        let p = bootstrap_curve(&runs, 1000, 0);
        assert_eq!(p.len(), 3);
        assert!((p[1].mean - 0.3).abs() < 1e-12 && p[1].n == 3);
        assert!((p[2].mean - 0.8).abs() < 1e-12 && p[2].n == 2);
        for q in &p {
            assert!(q.lo <= q.mean && q.mean <= q.hi, "{q:?}");
        }
        assert_eq!((p[0].lo, p[0].hi), (0.0, 0.0));
        assert!(p[1].lo >= 0.1 && p[1].hi <= 0.5 && p[1].hi > p[1].lo);
        assert_eq!(p, bootstrap_curve(&runs, 1000, 0));
    }
}

//! The ensemble's reduction: the chunks' realizations (in realization order, whatever the
//! threads) into the means, standard errors, controlled estimates and histogram of
//! [`EnsembleStats`].

use super::{ChunkResult, EnsembleSettings, EnsembleStats, controls};

/// Mean and standard error of the mean, two-pass, in slice order.
pub fn mean_se(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = values.clone().count() as f64;
    let mean = values.clone().sum::<f64>() / n;
    let var = values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

pub(super) fn reduce(
    channels: Vec<&'static str>,
    settings: &EnsembleSettings,
    count: u64,
    results: &[ChunkResult],
) -> EnsembleStats {
    let mut histogram = vec![0u64; results.first().map_or(0, |r| r.1.len())];
    let mut realizations = Vec::new();
    let mut indexed = Vec::new();
    let mut non_finite = 0;
    for (chunk, h, _) in results {
        histogram.iter_mut().zip(h).for_each(|(a, b)| *a += b);
        for r in chunk {
            match r {
                Some(r) => {
                    indexed.push(((realizations.len() as u64) + non_finite, r));
                    realizations.push(r);
                }
                None => non_finite += 1,
            }
        }
    }
    let valid = realizations.len();
    let (mut mean, mut se) = (Vec::new(), Vec::new());
    for i in 0..channels.len() {
        let (m, s) = if valid >= 2 { mean_se(realizations.iter().map(|r| r.means[i])) } else { (f64::NAN, f64::NAN) };
        mean.push(m);
        se.push(s);
    }
    let full_turns = realizations.iter().filter(|r| r.full_turn).count();
    let controlled = controls::estimate(&indexed, channels.len(), (&mean, &se));
    EnsembleStats {
        channels,
        mean,
        se,
        controlled,
        realizations: count,
        valid: valid as u64,
        non_finite,
        samples_per_realization: settings.samples(),
        histogram,
        full_turn_fraction: if valid > 0 { full_turns as f64 / valid as f64 } else { f64::NAN },
        turn_rate: if valid >= 2 { mean_se(realizations.iter().map(|r| r.turn_rate)) } else { (f64::NAN, f64::NAN) },
        spectra: Vec::new(),
    }
}

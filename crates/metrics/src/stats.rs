//! Order statistics and means with numpy's conventions.

/// The median with `numpy.nanmedian`'s conventions: NaN values are ignored,
/// infinities are kept, and for an even count the result is the mean of the
/// two middle values. `None` if no value is left.
pub fn nanmedian(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    median_in_place(&mut v)
}

/// The median of NaN-free `values`, reordering them; numpy's convention for
/// an even count (mean of the two middle values). `None` if empty.
pub(crate) fn median_in_place(v: &mut [f64]) -> Option<f64> {
    let n = v.len();
    if n == 0 {
        return None;
    }
    let (left, &mut upper, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    if n % 2 == 1 {
        return Some(upper);
    }
    let lower = left.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Some(mean2(lower, upper))
}

/// `(a + b) / 2` as numpy computes the mean of two values (`a + b` first;
/// infinities of opposite sign give NaN).
fn mean2(a: f64, b: f64) -> f64 {
    (a + b) / 2.0
}

/// The mean with `numpy.nanmean`'s conventions: NaN values are ignored;
/// `None` if no value is left.
pub fn nanmean(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values.into_iter().filter(|v| !v.is_nan()) {
        sum += v;
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_matches_numpy() {
        // numpy.median([3, 1, 4, 2]) == 2.5; numpy.median([5, 1, 3]) == 3.0
        assert_eq!(nanmedian(&[3.0, 1.0, 4.0, 2.0]), Some(2.5));
        assert_eq!(nanmedian(&[5.0, 1.0, 3.0]), Some(3.0));
        // numpy.nanmedian([nan, 1, 2, nan, 10, 7]) == 4.5
        assert_eq!(
            nanmedian(&[f64::NAN, 1.0, 2.0, f64::NAN, 10.0, 7.0]),
            Some(4.5)
        );
        // Infinities are ordinary values: numpy.nanmedian([1, inf, 2]) == 2.
        assert_eq!(nanmedian(&[1.0, f64::INFINITY, 2.0]), Some(2.0));
        assert_eq!(nanmedian(&[f64::NAN]), None);
        assert_eq!(nanmedian(&[]), None);
        // Repeated middle values.
        assert_eq!(nanmedian(&[2.0, 2.0, 1.0, 9.0]), Some(2.0));
    }

    #[test]
    fn mean_skips_nan() {
        assert_eq!(nanmean([1.0, f64::NAN, 2.0]), Some(1.5));
        assert_eq!(nanmean([f64::NAN]), None);
    }
}

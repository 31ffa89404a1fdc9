//! Order statistics the fit and the quality report share: a quantile of values taken by rank,
//! without sorting them all.

/// The value at rank ⌊q·n⌋ (clamped to the last) of `v` in ascending order; `None` when empty.
/// q = 0.5 is the median, the upper one of an even count. Reorders `v`.
pub(crate) fn quantile(v: &mut [f64], q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let k = ((q * v.len() as f64) as usize).min(v.len() - 1);
    Some(*v.select_nth_unstable_by(k, f64::total_cmp).1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranks_match_a_sort() {
        let values = [5.0, -1.0, 3.5, 3.5, 9.0, 0.0, 2.0];
        let mut sorted = values;
        sorted.sort_by(f64::total_cmp);
        for q in [0.0, 0.25, 0.5, 0.95, 1.0] {
            let k = ((q * 7.0) as usize).min(6);
            assert_eq!(quantile(&mut values.clone(), q), Some(sorted[k]), "q = {q}");
        }
        assert_eq!(quantile(&mut [], 0.5), None);
    }
}

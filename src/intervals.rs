//! Lookups in sorted breakpoints: which interval of a grid, a law's nodes or a spline's
//! knots holds a point.

/// The index `i` of the interval `[items[i], items[i + 1])` that holds a point, for sorted
/// `items` of which `at_or_before` holds for a prefix (those at or before the point): the
/// first interval for a point before them all, the last for one at or after the last item.
/// Needs two items or more to name an interval; with fewer it is 0.
pub(crate) fn interval<T>(items: &[T], at_or_before: impl FnMut(&T) -> bool) -> usize {
    items
        .partition_point(at_or_before)
        .saturating_sub(1)
        .min(items.len().saturating_sub(2))
}

#[cfg(test)]
mod tests {
    use super::interval;

    #[test]
    fn the_interval_holds_the_point_and_ends_are_clamped() {
        let knots = [0.0, 1.0, 2.5, 4.0];
        let at = |x: f64| interval(&knots, |&k| k <= x);
        assert_eq!(at(-1.0), 0);
        assert_eq!(at(0.0), 0);
        assert_eq!(at(0.99), 0);
        assert_eq!(at(1.0), 1);
        assert_eq!(at(3.0), 2);
        assert_eq!(at(4.0), 2);
        assert_eq!(at(9.0), 2);
        // Against a scan of the definition on many points.
        for k in 0..400 {
            let x = -0.5 + k as f64 * 0.0125;
            let scan = (0..knots.len() - 1)
                .rev()
                .find(|&i| knots[i] <= x)
                .unwrap_or(0);
            assert_eq!(at(x), scan, "x = {x}");
        }
        assert_eq!(interval(&[1.0], |&k| k <= 2.0), 0);
    }
}

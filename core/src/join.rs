//! Two independent jobs of one frame, on two threads or in turn: the one home of "run both, pass
//! a panic on", for the nodes that split a frame's work while a pool worker idles.

/// Runs `a` and `b` and returns both results: `b` on a second (scoped) thread while `a` runs here
/// when `parallel`, otherwise `a` then `b` on this thread. A panic in either is passed on as it is
/// (there is no result to keep).
pub fn join<A, B>(parallel: bool, a: impl FnOnce() -> A, b: impl FnOnce() -> B + Send) -> (A, B)
where
    B: Send,
{
    if !parallel {
        let ra = a();
        return (ra, b());
    }
    std::thread::scope(|scope| {
        let other = scope.spawn(b);
        let ra = a();
        (ra, other.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_results_either_way_and_a_panic_is_passed_on() {
        for parallel in [false, true] {
            let mut here = Vec::new();
            let (a, b) = join(parallel, || here.push(1), || 2 + 2);
            assert_eq!((a, b, here), ((), 4, vec![1]));
        }
        let caught = std::panic::catch_unwind(|| join(true, || 1, || -> i32 { panic!("in b") }));
        assert!(caught.is_err());
    }
}

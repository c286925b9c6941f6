//! Reference windows and the ring buffer: order, holding the last sample,
//! validation, and agreement with the precomputed reference.

use cesmpc_control::{ReferenceBuffer, ReferenceSample, ReferenceWindow};
use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;

/// A valid sample tagged by `k` (in `q[0]`), for a redundant arm (N = 3, D = 2).
fn sample(k: usize) -> ReferenceSample<3, 2> {
    let angle = 0.1 * k as f64;
    ReferenceSample {
        q: Vector3::new(k as f64, 0.0, 0.0),
        qd: Vector3::zeros(),
        qdd: Vector3::zeros(),
        position: Vector2::new(angle.cos(), angle.sin()),
        tangent: Vector2::new(-angle.sin(), angle.cos()),
    }
}

fn tags(window: &ReferenceWindow<'_, 3, 2>, count: usize) -> Vec<usize> {
    (0..count).map(|i| window.sample(i).q[0] as usize).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// After any number of pushes the window holds the last `capacity`
    /// samples, oldest first, and reading beyond its end holds the newest.
    #[test]
    fn the_buffer_holds_the_newest_samples_in_order(capacity in 1usize..20, pushes in 1usize..60) {
        let mut buffer = ReferenceBuffer::new(capacity).unwrap();
        for k in 0..pushes {
            buffer.push(sample(k)).unwrap();
        }
        let window = buffer.window().unwrap();
        let first = pushes.saturating_sub(capacity);
        let expected: Vec<usize> = (first..pushes).chain(std::iter::repeat_n(pushes - 1, 3)).collect();
        prop_assert_eq!(window.len(), pushes - first);
        prop_assert_eq!(tags(&window, expected.len()), expected);
        prop_assert_eq!(window.iter().count(), window.len());
        prop_assert_eq!(window.current().q[0] as usize, first);
    }
}

#[test]
fn invalid_samples_and_empty_windows_are_errors() {
    let mut buffer = ReferenceBuffer::<3, 2>::new(4).unwrap();
    assert!(buffer.window().is_err(), "empty buffer");
    assert!(ReferenceBuffer::<3, 2>::new(0).is_err());
    let mut bad = sample(0);
    bad.tangent *= 2.0;
    let e = buffer.push(bad).unwrap_err();
    assert!(e.to_string().contains("tangent") && e.to_string().contains("unit"), "{e}");
    let mut bad = sample(0);
    bad.qdd[2] = f64::NAN;
    let e = buffer.push(bad).unwrap_err();
    assert!(e.to_string().contains("reference.qdd[2]"), "{e}");
    assert!(buffer.is_empty(), "a rejected sample is not stored");
    assert!(ReferenceWindow::<3, 2>::new(&[]).is_err());
    let samples = [sample(0), bad];
    let e = ReferenceWindow::new(&samples).unwrap_err();
    assert!(e.to_string().contains("window sample 1"), "{e}");
    let window = ReferenceWindow::from_parts(&samples[..0], &samples[..1]).unwrap();
    assert_eq!(window.len(), 1);
    assert_eq!(tags(&window, 2), [0, 0]);
    assert_eq!(window.current().q[0].to_bits(), 0f64.to_bits(), "the tail alone is the window");
    // The buffer's count: each push until it is full, then its capacity.
    for k in 0..6 {
        buffer.push(sample(k)).unwrap();
        assert_eq!((buffer.len(), buffer.is_empty()), ((k + 1).min(4), false));
    }
    assert_eq!(buffer.capacity(), 4);
    buffer.clear();
    assert_eq!((buffer.len(), buffer.is_empty()), (0, true));
    assert!(buffer.window().is_err(), "nothing is held after clearing");
}

/// `skip(n)` is the window from `n` periods ahead: its samples are the
/// window's from `n` on, across the two halves of a ring buffer and beyond
/// the end (the last sample held).
#[test]
fn a_skipped_window_is_the_window_from_n_on() {
    let sample = |k: usize| ReferenceSample::<2, 2> {
        q: Vector2::new(k as f64, 0.0),
        qd: Vector2::zeros(),
        qdd: Vector2::zeros(),
        position: Vector2::zeros(),
        tangent: Vector2::new(1.0, 0.0),
    };
    let mut buffer = ReferenceBuffer::new(5).unwrap();
    for k in 0..8 {
        buffer.push(sample(k)).unwrap(); // wraps: the window spans both halves
    }
    let window = buffer.window().unwrap();
    for n in 0..8 {
        let skipped = window.skip(n);
        assert_eq!(skipped.len(), window.len().saturating_sub(n).max(1), "n = {n}");
        for i in 0..6 {
            assert_eq!(skipped.sample(i).q, window.sample(n + i).q, "n = {n}, i = {i}");
        }
    }
}

/// A window shorter than a reader's length is refused unless it holds its
/// last sample explicitly; `skip` keeps the policy; a whole run's
/// reference holds its end point, a streamed buffer does not.
#[test]
fn a_short_window_is_refused_unless_it_holds_its_last_sample() {
    let samples: Vec<_> = (0..3).map(sample).collect();
    let window = ReferenceWindow::new(&samples).unwrap();
    assert!(!window.holds_last());
    assert!(window.require(3).is_ok() && window.require(1).is_ok());
    let e = window.require(4).unwrap_err();
    assert!(e.to_string().contains("reads 4 samples") && e.to_string().contains("holding_last"), "{e}");
    assert_eq!(e.value as usize, 3, "the samples held");
    let held = window.holding_last();
    assert!(held.holds_last() && held.require(100).is_ok());
    assert_eq!(tags(&held, 5), [0, 1, 2, 2, 2], "holding repeats the last sample");
    assert!(held.skip(1).holds_last() && !window.skip(1).holds_last());
    assert!(window.skip(1).require(3).is_err() && window.skip(1).require(2).is_ok());
    let mut buffer = ReferenceBuffer::new(4).unwrap();
    buffer.push(sample(0)).unwrap();
    assert!(!buffer.window().unwrap().holds_last(), "a buffer not yet full is not a stopped trajectory");
}

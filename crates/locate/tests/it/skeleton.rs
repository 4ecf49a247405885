//! `skeleton`: thinning keeps a line's middle and a loop's topology.

use locate::skeleton;

/// A 5 px wide bar thins to its middle row.
#[test]
fn a_bar_thins_to_its_middle_row() {
    let ink: Vec<[f64; 2]> = (0..5).flat_map(|y| (0..40).map(move |x| [x as f64 + 10.5, y as f64 + 20.5])).collect();
    let skel = skeleton(&ink);
    let middle = skel.iter().filter(|p| p[1] == 22.5).count();
    assert!(middle >= 34 && middle == skel.len(), "{skel:?}");
}

/// A ring stays one closed ring: thinning keeps a loop's topology.
#[test]
fn a_ring_thins_to_a_closed_ring() {
    let ink: Vec<[f64; 2]> =
        (0..41 * 41).map(|i| [(i % 41) as f64 + 0.5, (i / 41) as f64 + 0.5]).filter(|p| ((p[0] - 20.5).hypot(p[1] - 20.5) - 15.0).abs() <= 2.5).collect();
    let skel = skeleton(&ink);
    // Every angle of the ring has a skeleton pixel near radius 15.
    for k in 0..36 {
        let a = k as f64 * std::f64::consts::TAU / 36.0;
        let q = [20.5 + 15.0 * a.cos(), 20.5 + 15.0 * a.sin()];
        assert!(skel.iter().any(|p| (p[0] - q[0]).hypot(p[1] - q[1]) < 1.5), "gap at {k}");
    }
    assert!(skel.len() < ink.len() / 3, "{} of {}", skel.len(), ink.len());
}

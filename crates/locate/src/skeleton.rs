//! The centreline of a set of ink pixels (Zhang–Suen thinning).

/// The centreline of the ink pixels `ink` (centres at +0.5), by Zhang and Suen's thinning:
/// border pixels are peeled off in two alternating sub-passes, each removing a pixel only if
/// that keeps its neighbourhood connected and does not shorten a line's end.
pub fn skeleton(ink: &[[f64; 2]]) -> Vec<[f64; 2]> {
    if ink.is_empty() {
        return Vec::new();
    }
    let (x0, y0) = ink.iter().fold((f64::MAX, f64::MAX), |(a, b), p| (a.min(p[0]), b.min(p[1])));
    let cell = |p: &[f64; 2]| ((p[0] - x0) as usize + 1, (p[1] - y0) as usize + 1);
    let (w, h) = ink.iter().map(cell).fold((0, 0), |(a, b), (x, y)| (a.max(x + 2), b.max(y + 2)));
    let mut on = vec![false; w * h];
    ink.iter().map(cell).for_each(|(x, y)| on[y * w + x] = true);
    loop {
        let mut changed = false;
        for pass in 0..2 {
            let mut drop = Vec::new();
            for y in 1..h - 1 {
                for x in 1..w - 1 {
                    if !on[y * w + x] {
                        continue;
                    }
                    // Neighbours p2..p9, clockwise from north.
                    let at = |dx: isize, dy: isize| on[(y as isize + dy) as usize * w + (x as isize + dx) as usize];
                    let n = [at(0, -1), at(1, -1), at(1, 0), at(1, 1), at(0, 1), at(-1, 1), at(-1, 0), at(-1, -1)];
                    let count = n.iter().filter(|&&v| v).count();
                    let turns = (0..8).filter(|&i| !n[i] && n[(i + 1) % 8]).count();
                    let (p2, p4, p6, p8) = (n[0], n[2], n[4], n[6]);
                    let side = if pass == 0 { !(p2 && p4 && p6) && !(p4 && p6 && p8) } else { !(p2 && p4 && p8) && !(p2 && p6 && p8) };
                    if (2..=6).contains(&count) && turns == 1 && side {
                        drop.push(y * w + x);
                    }
                }
            }
            changed |= !drop.is_empty();
            drop.into_iter().for_each(|i| on[i] = false);
        }
        if !changed {
            break;
        }
    }
    (0..w * h).filter(|&i| on[i]).map(|i| [x0 + (i % w) as f64 - 1.0, y0 + (i / w) as f64 - 1.0]).collect()
}

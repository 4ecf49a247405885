//! Reading order: boxes (digits found in a photo) sorted left to right within a line, lines
//! top to bottom.

/// The order in which `boxes` (`[x0, y0, x1, y1]`, y down) are read: lines top to bottom, each
/// left to right. A box joins the line of the boxes before it (taken by their centres' height,
/// top first) when its centre lies within half the line's median box height of the line's
/// mean centre; otherwise it starts the next line. Boxes on a sloping line are read as one
/// line while the slope moves less than half a box height from one box to the line's mean.
pub fn reading_order(boxes: &[[f64; 4]]) -> Vec<usize> {
    let centre = |b: &[f64; 4]| ((b[1] + b[3]) / 2.0, (b[0] + b[2]) / 2.0);
    let mut by_height: Vec<usize> = (0..boxes.len()).collect();
    by_height.sort_by(|&a, &b| centre(&boxes[a]).0.total_cmp(&centre(&boxes[b]).0));
    let mut lines: Vec<Vec<usize>> = Vec::new();
    for i in by_height {
        let y = centre(&boxes[i]).0;
        let fits = lines.last().is_some_and(|line| {
            let mean = line.iter().map(|&j| centre(&boxes[j]).0).sum::<f64>() / line.len() as f64;
            let mut heights: Vec<f64> = line.iter().map(|&j| boxes[j][3] - boxes[j][1]).collect();
            heights.sort_by(f64::total_cmp);
            (y - mean).abs() <= heights[heights.len() / 2] / 2.0
        });
        match lines.last_mut() {
            Some(line) if fits => line.push(i),
            _ => lines.push(vec![i]),
        }
    }
    lines
        .into_iter()
        .flat_map(|mut line| {
            line.sort_by(|&a, &b| centre(&boxes[a]).1.total_cmp(&centre(&boxes[b]).1));
            line
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two lines of jittered boxes given shuffled come back as written: the first line left to
    /// right, then the second.
    #[test]
    fn two_lines_read_as_written() {
        // Line 1: "3 7 6 6" at y ≈ 20–50, jittered ±4 px; line 2: "1 2" at y ≈ 80–110.
        let written = [
            [10.0, 22.0, 30.0, 52.0],
            [40.0, 18.0, 58.0, 48.0],
            [70.0, 24.0, 90.0, 54.0],
            [100.0, 20.0, 121.0, 50.0],
            [12.0, 80.0, 25.0, 110.0],
            [35.0, 83.0, 55.0, 113.0],
        ];
        let shuffled = [3usize, 5, 0, 4, 2, 1];
        let boxes: Vec<[f64; 4]> = shuffled.iter().map(|&k| written[k]).collect();
        let order: Vec<usize> = reading_order(&boxes).into_iter().map(|i| shuffled[i]).collect();
        assert_eq!(order, vec![0, 1, 2, 3, 4, 5]);
    }

    /// One box, and none.
    #[test]
    fn trivial_inputs() {
        assert_eq!(reading_order(&[]), Vec::<usize>::new());
        assert_eq!(reading_order(&[[0.0, 0.0, 1.0, 1.0]]), vec![0]);
    }
}

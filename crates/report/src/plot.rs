//! Dependency-free SVG charts for reports (scatter plots with an optional line).

use crate::svg::{chars_in, chart_start, esc, nice_ticks, wrap};

/// A scatter of `points` in `[x0, x1] x [y0, y1]`, with an optional polyline (e.g. binned
/// means) drawn over it. At most `max_points` points are drawn, evenly strided, so files stay
/// small; the caption says how many.
pub struct Scatter<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    pub points: &'a [(f64, f64)],
    pub line: &'a [(f64, f64)],
    pub max_points: usize,
}

impl Scatter<'_> {
    pub fn svg(&self) -> String {
        let (w, m) = (640.0, 60.0);
        // The title wraps to the canvas; the plot area moves down by its extra lines.
        let title = wrap(self.title, chars_in(w - 2.0 * m, 14.0));
        let top = 18.0 * title.len().saturating_sub(1) as f64;
        let h = 480.0 + top;
        // Axes span whole ticks at round values, so a tick never reads 150.80.
        let (xt, xd) = nice_ticks(self.x_range.0, self.x_range.1, 5);
        let (yt, yd) = nice_ticks(self.y_range.0, self.y_range.1, 5);
        let (x0, x1) = (xt[0], xt[xt.len() - 1]);
        let (y0, y1) = (yt[0], yt[yt.len() - 1]);
        let sx = |x: f64| m + (x - x0) / (x1 - x0).max(1e-12) * (w - 2.0 * m);
        let sy = |y: f64| h - m - (y - y0) / (y1 - y0).max(1e-12) * (h - top - 2.0 * m);
        let mut s = chart_start(w, h, &title);
        s += &format!(
            "<path d=\"M{m} {} H{} M{m} {} V{}\" stroke=\"black\"/>\n",
            h - m,
            w - m,
            h - m,
            top + m
        );
        for &fx in &xt {
            s += &format!(
                "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{fx:.xd$}</text>\n",
                sx(fx),
                h - m + 16.0
            );
        }
        for &fy in &yt {
            s += &format!(
                "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{fy:.yd$}</text>\n",
                m - 6.0,
                sy(fy) + 4.0
            );
        }
        s += &format!(
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n",
            w / 2.0,
            h - 16.0,
            esc(self.x_label)
        );
        s += &format!(
            "<text x=\"16\" y=\"{}\" text-anchor=\"middle\" transform=\"rotate(-90 16 {})\">{}</text>\n",
            h / 2.0,
            h / 2.0,
            esc(self.y_label)
        );
        let stride = self.points.len().div_ceil(self.max_points.max(1)).max(1);
        let mut drawn = 0;
        s += "<g fill=\"#1f77b4\" fill-opacity=\"0.25\">\n";
        for &(x, y) in self.points.iter().step_by(stride) {
            if x.is_finite() && y.is_finite() {
                s += &format!(
                    "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"1.6\"/>\n",
                    sx(x),
                    sy(y)
                );
                drawn += 1;
            }
        }
        s += "</g>\n";
        let pts: Vec<String> = self
            .line
            .iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|&(x, y)| format!("{:.1},{:.1}", sx(x), sy(y)))
            .collect();
        if pts.len() > 1 {
            s += &format!(
                "<polyline points=\"{}\" fill=\"none\" stroke=\"#d62728\" stroke-width=\"2\"/>\n",
                pts.join(" ")
            );
        }
        // Only a scatter says how much of it is drawn.
        if !self.points.is_empty() {
            s += &format!(
                "<text x=\"{}\" y=\"{}\" text-anchor=\"end\" fill=\"#555\">{drawn} of {} points shown</text>\n",
                w - m,
                top + 44.0,
                self.points.len()
            );
        }
        s + "</svg>\n"
    }
}

/// A running mean over `k` points, for the noisy per-iteration losses.
pub fn running_mean(p: &[(f64, f64)], k: usize) -> Vec<(f64, f64)> {
    (0..p.len())
        .map(|i| {
            let lo = i.saturating_sub(k - 1);
            let ys = &p[lo..=i];
            (
                p[i].0,
                ys.iter().map(|q| q.1).sum::<f64>() / ys.len() as f64,
            )
        })
        .collect()
}

/// The x and y extents of `p`.
pub fn bounds(p: &[(f64, f64)]) -> ((f64, f64), (f64, f64)) {
    let f = |sel: fn(&(f64, f64)) -> f64| {
        p.iter()
            .map(sel)
            .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)))
    };
    (f(|q| q.0), f(|q| q.1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_values_covering_the_data() {
        let points = [(150.8, 0.013), (603.2, 0.088)];
        let svg = Scatter {
            title: "loss",
            x_label: "iteration",
            y_label: "value",
            x_range: (150.8, 603.2),
            y_range: (0.013, 0.088),
            points: &points,
            line: &[],
            max_points: 10,
        }
        .svg();
        for label in [">100<", ">700<", ">0.00<", ">0.10<"] {
            assert!(svg.contains(label), "missing tick {label}");
        }
        assert!(!svg.contains("150.80") && !svg.contains("0.013"));
        assert!(svg.contains("2 of 2 points shown"));
    }

    #[test]
    fn running_mean_and_bounds() {
        let p = [(0.0, 2.0), (1.0, 4.0), (2.0, 0.0)];
        assert_eq!(
            running_mean(&p, 2),
            vec![(0.0, 2.0), (1.0, 3.0), (2.0, 2.0)]
        );
        assert_eq!(bounds(&p), ((0.0, 2.0), (0.0, 4.0)));
    }
}

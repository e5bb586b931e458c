//! Dependency-free line charts of several named series over one x axis (learning curves of
//! the recipe study's variants).

use crate::svg::{chars_in, chart_start, esc, nice_ticks, wrap, COLOURS};

/// One polyline per series, with a legend; series with no point are left out.
pub struct Lines<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: &'a [(String, Vec<(f64, f64)>)],
}

impl Lines<'_> {
    pub fn svg(&self) -> String {
        let drawn: Vec<&(String, Vec<(f64, f64)>)> =
            self.series.iter().filter(|s| !s.1.is_empty()).collect();
        let (w, m, legend_w) = (760.0, 60.0, 150.0);
        let title = wrap(self.title, chars_in(w - 2.0 * m, 14.0));
        let top = 18.0 * title.len().saturating_sub(1) as f64;
        let h = 440.0 + top;
        let pts = drawn.iter().flat_map(|s| s.1.iter());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(x, y) in pts.filter(|p| p.0.is_finite() && p.1.is_finite()) {
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
        if x0 > x1 {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let (xt, xd) = nice_ticks(x0, x1.max(x0 + 1e-6), 6);
        let (yt, yd) = nice_ticks(y0.min(0.0), y1.max(y0 + 1e-6), 5);
        let (x0, x1) = (xt[0], xt[xt.len() - 1]);
        let (y0, y1) = (yt[0], yt[yt.len() - 1]);
        let right = w - m - legend_w;
        let sx = |x: f64| m + (x - x0) / (x1 - x0).max(1e-12) * (right - m);
        let sy = |y: f64| h - m - (y - y0) / (y1 - y0).max(1e-12) * (h - top - 2.0 * m);
        let mut s = chart_start(w, h, &title);
        for &t in &xt {
            s += &format!(
                "<path d=\"M{0:.1} {1:.1} V{2:.1}\" stroke=\"#eee\"/>\
                 <text x=\"{0:.1}\" y=\"{3:.1}\" text-anchor=\"middle\">{t:.xd$}</text>\n",
                sx(t),
                top + m,
                h - m,
                h - m + 16.0
            );
        }
        for &t in &yt {
            s += &format!(
                "<path d=\"M{m} {0:.1} H{right:.1}\" stroke=\"#eee\"/>\
                 <text x=\"{1:.1}\" y=\"{2:.1}\" text-anchor=\"end\">{t:.yd$}</text>\n",
                sy(t),
                m - 6.0,
                sy(t) + 4.0
            );
        }
        s += &format!(
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\n\
             <text x=\"16\" y=\"{:.1}\" text-anchor=\"middle\" transform=\"rotate(-90 16 {:.1})\">{}</text>\n",
            (m + right) / 2.0,
            h - 16.0,
            esc(self.x_label),
            (top + h) / 2.0,
            (top + h) / 2.0,
            esc(self.y_label)
        );
        for (i, (name, p)) in drawn.iter().map(|s| (&s.0, &s.1)).enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let finite: Vec<(f64, f64)> = p
                .iter()
                .filter(|q| q.0.is_finite() && q.1.is_finite())
                .map(|q| (sx(q.0), sy(q.1)))
                .collect();
            let d: Vec<String> = finite
                .iter()
                .enumerate()
                .map(|(k, q)| format!("{}{:.1} {:.1}", if k == 0 { 'M' } else { 'L' }, q.0, q.1))
                .collect();
            // Markers: a series of one point draws no line.
            for q in &finite {
                s += &format!(
                    "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"2.5\" fill=\"{colour}\"/>\n",
                    q.0, q.1
                );
            }
            let y = top + m + 18.0 * i as f64;
            s += &format!(
                "<path d=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\"/>\n\
                 <rect x=\"{:.1}\" y=\"{:.1}\" width=\"12\" height=\"12\" fill=\"{colour}\"/>\
                 <text x=\"{:.1}\" y=\"{:.1}\">{}</text>\n",
                d.join(" "),
                right + 12.0,
                y - 10.0,
                right + 30.0,
                y,
                esc(name)
            );
        }
        s + "</svg>\n"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_line_and_legend_entry_per_series_with_points() {
        let series = vec![
            ("a & b".to_string(), vec![(0.0, 1.0), (10.0, 3.0)]),
            ("empty".to_string(), vec![]),
            ("c".to_string(), vec![(5.0, 2.0), (7.0, f64::NAN)]),
        ];
        let svg = Lines {
            title: "curves",
            x_label: "episodes",
            y_label: "SR (%)",
            series: &series,
        }
        .svg();
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
        assert_eq!(svg.matches("stroke-width=\"1.5\"").count(), 2);
        assert_eq!(
            svg.matches("<circle").count(),
            3,
            "one marker per finite point"
        );
        assert!(svg.contains("a &amp; b") && !svg.contains(">empty<"));
        assert!(!svg.contains("NaN"));
    }
}

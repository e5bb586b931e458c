//! Dependency-free SVG charts for reports (scatter plots with an optional line).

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

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Scatter<'_> {
    pub fn svg(&self) -> String {
        let (w, h, m) = (640.0, 480.0, 60.0);
        let (x0, x1) = self.x_range;
        let (y0, y1) = self.y_range;
        let sx = |x: f64| m + (x - x0) / (x1 - x0).max(1e-12) * (w - 2.0 * m);
        let sy = |y: f64| h - m - (y - y0) / (y1 - y0).max(1e-12) * (h - 2.0 * m);
        let mut s = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
             font-family=\"sans-serif\" font-size=\"12\">\n\
             <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
        );
        s += &format!(
            "<text x=\"{}\" y=\"24\" text-anchor=\"middle\" font-size=\"14\">{}</text>\n",
            w / 2.0,
            esc(self.title)
        );
        // Axes with 5 ticks each.
        s += &format!(
            "<path d=\"M{m} {} H{} M{m} {} V{m}\" stroke=\"black\"/>\n",
            h - m,
            w - m,
            h - m
        );
        for i in 0..=5 {
            let fx = x0 + (x1 - x0) * i as f64 / 5.0;
            let fy = y0 + (y1 - y0) * i as f64 / 5.0;
            s += &format!(
                "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{fx:.2}</text>\n",
                sx(fx),
                h - m + 16.0
            );
            s += &format!(
                "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{fy:.2}</text>\n",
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
        s += &format!(
            "<text x=\"{}\" y=\"44\" text-anchor=\"end\" fill=\"#555\">{drawn} of {} points shown</text>\n",
            w - m,
            self.points.len()
        );
        s + "</svg>\n"
    }
}

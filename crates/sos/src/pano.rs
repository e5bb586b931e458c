//! From a box in one of the 36 discrete views to a rectangle of panorama cells
//! (docs/DESIGN.md 3.1, supplementary 1.2 "coordinate transformation").
//!
//! Camera model (Matterport3DSimulator): 640 x 480 images, vertical field of view 60 degrees,
//! view `i` looks at heading `30 deg * (i % 12)` and elevation `30 deg * (i / 12 - 1)`.
//! Headings grow clockwise seen from above; image rows grow downwards.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

pub const IMAGE_WIDTH: f64 = 640.0;
pub const IMAGE_HEIGHT: f64 = 480.0;
/// Focal length in pixels: `240 / tan(30 deg)`.
pub fn focal_length() -> f64 {
    (IMAGE_HEIGHT / 2.0) / (PI / 6.0).tan()
}

/// (heading, elevation) in radians of discrete view `view` (0..36).
pub fn view_angles(view: usize) -> (f64, f64) {
    let step = PI / 6.0;
    ((view % 12) as f64 * step, ((view / 12) as f64 - 1.0) * step)
}

/// Ray through pixel `(px, py)` of a view pitched by `view_elevation`: (heading relative to
/// the view's heading, absolute elevation), radians.
pub fn pixel_angles(px: f64, py: f64, view_elevation: f64) -> (f64, f64) {
    let (right, down, forward) = (
        px - IMAGE_WIDTH / 2.0,
        py - IMAGE_HEIGHT / 2.0,
        focal_length(),
    );
    let (s, c) = view_elevation.sin_cos();
    // Pitch the camera up by the view's elevation: image "down" is -up.
    let up = -down * c + forward * s;
    let ahead = forward * c + down * s;
    (
        right.atan2(ahead),
        up.atan2((right * right + ahead * ahead).sqrt()),
    )
}

/// A box in the panorama, in (possibly fractional) cells of a `W x H` mask. Columns may lie
/// outside `0..W` (a box that crosses heading 0 wraps around); rows are clamped to `0..=H`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanoRect {
    pub u0: f64,
    pub u1: f64,
    pub r0: f64,
    pub r1: f64,
}

/// Why a view box was left out of the masks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxProblem {
    /// A coordinate is NaN or infinite.
    NotFinite,
    /// Width or height is zero or negative.
    NotPositive,
    /// The box lies entirely outside the 640 x 480 image.
    OutsideImage,
    /// The view index is not in 0..36.
    BadView,
}

/// Maps box `[x, y, w, h]` (pixels) of view `view` to the panorama: its four corners become
/// (heading, elevation) rays, the rectangle around them becomes columns
/// `u = W * heading / 2pi` (headings relative to the view's own, so no wrap inside one box) and
/// rows `r = H * (0.5 - elevation / (pi/2))` clamped to `[0, H]`. A box sticking out of the
/// image is clipped to it first.
pub fn view_box_to_pano(
    view: usize,
    bbox: [f64; 4],
    width: usize,
    height: usize,
) -> Result<PanoRect, BoxProblem> {
    let [x, y, w, h] = bbox;
    if !(x.is_finite() && y.is_finite() && w.is_finite() && h.is_finite()) {
        return Err(BoxProblem::NotFinite);
    }
    if w <= 0.0 || h <= 0.0 {
        return Err(BoxProblem::NotPositive);
    }
    if view >= 36 {
        return Err(BoxProblem::BadView);
    }
    let (x0, x1) = (x.max(0.0), (x + w).min(IMAGE_WIDTH));
    let (y0, y1) = (y.max(0.0), (y + h).min(IMAGE_HEIGHT));
    if x0 >= x1 || y0 >= y1 {
        return Err(BoxProblem::OutsideImage);
    }
    let (vh, ve) = view_angles(view);
    let corners = [(x0, y0), (x1, y0), (x0, y1), (x1, y1)].map(|(px, py)| pixel_angles(px, py, ve));
    let (mut hmin, mut hmax, mut emin, mut emax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (rh, e) in corners {
        hmin = hmin.min(rh);
        hmax = hmax.max(rh);
        emin = emin.min(e);
        emax = emax.max(e);
    }
    let (wf, hf) = (width as f64, height as f64);
    let row = |e: f64| (hf * (0.5 - e / FRAC_PI_2)).clamp(0.0, hf);
    Ok(PanoRect {
        u0: wf * (vh + hmin) / TAU,
        u1: wf * (vh + hmax) / TAU,
        r0: row(emax),
        r1: row(emin),
    })
}

/// The cells a rectangle covers: `floor(min) .. ceil(max) - 1` on each axis, at least one
/// cell. Returns (first column, number of columns, first row, last row inclusive); columns
/// are taken modulo `W` by the caller, and the count is capped at `W`.
pub fn rect_cells(r: &PanoRect, width: usize, height: usize) -> (i64, usize, usize, usize) {
    let c0 = r.u0.floor() as i64;
    let c1 = (r.u1.ceil() as i64 - 1).max(c0);
    let ncols = ((c1 - c0 + 1) as usize).min(width);
    let last = height - 1;
    let r0 = (r.r0.floor() as usize).min(last);
    let r1 = ((r.r1.ceil() as i64 - 1).max(0) as usize).clamp(r0, last);
    (c0, ncols, r0, r1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() < tol, "{a} != {b}");
    }

    #[test]
    fn centre_pixel_is_the_view_direction() {
        for view in [0, 5, 13, 30] {
            let (vh, ve) = view_angles(view);
            let (rh, e) = pixel_angles(320.0, 240.0, ve);
            close(rh, 0.0, 1e-12);
            close(e, ve, 1e-12);
            assert!(vh < TAU);
        }
        // Top edge of a level view is 30 degrees up; the right edge is atan(320 / f) right.
        let (_, e) = pixel_angles(320.0, 0.0, 0.0);
        close(e, PI / 6.0, 1e-12);
        let (rh, _) = pixel_angles(640.0, 240.0, 0.0);
        close(rh, (320.0 / focal_length()).atan(), 1e-12);
    }

    #[test]
    fn a_full_level_view_box_spans_its_field_of_view() {
        // View 12 (heading 0, level): the full image covers headings +-atan(320/f) and
        // elevations +-30 deg -> rows H * (0.5 -+ 1/3).
        let r = view_box_to_pano(12, [0.0, 0.0, 640.0, 480.0], 512, 128).unwrap();
        let half = (320.0 / focal_length()).atan();
        // The corners are higher than the top-centre ray: elevation of (0, 0) at level pitch.
        let (_, ecorner) = pixel_angles(0.0, 0.0, 0.0);
        close(r.u0, -512.0 * half / TAU, 1e-9);
        close(r.u1, 512.0 * half / TAU, 1e-9);
        close(r.r0, 128.0 * (0.5 - ecorner / FRAC_PI_2), 1e-9);
        assert!(r.r0 > 128.0 * (0.5 - 1.0 / 3.0) - 1e-9);
        let (c0, n, _, _) = rect_cells(&r, 512, 128);
        assert!(
            c0 < 0 && n > 0,
            "a box around heading 0 starts left of column 0"
        );
    }

    #[test]
    fn bad_boxes_are_named() {
        let f = |b| view_box_to_pano(0, b, 512, 128).unwrap_err();
        assert_eq!(f([f64::NAN, 0.0, 1.0, 1.0]), BoxProblem::NotFinite);
        assert_eq!(f([0.0, 0.0, 0.0, 5.0]), BoxProblem::NotPositive);
        assert_eq!(f([0.0, 0.0, 5.0, -1.0]), BoxProblem::NotPositive);
        assert_eq!(f([700.0, 0.0, 5.0, 5.0]), BoxProblem::OutsideImage);
        assert_eq!(
            view_box_to_pano(36, [0.0, 0.0, 1.0, 1.0], 512, 128).unwrap_err(),
            BoxProblem::BadView
        );
        // Partly outside: clipped, not refused.
        assert!(view_box_to_pano(0, [600.0, 400.0, 100.0, 100.0], 512, 128).is_ok());
    }

    #[test]
    fn cells_cover_floor_to_ceil_and_at_least_one() {
        let r = PanoRect {
            u0: 2.3,
            u1: 4.0,
            r0: 1.5,
            r1: 1.5,
        };
        assert_eq!(rect_cells(&r, 16, 8), (2, 2, 1, 1));
        let r = PanoRect {
            u0: -1.5,
            u1: 20.0,
            r0: 0.0,
            r1: 8.0,
        };
        assert_eq!(rect_cells(&r, 16, 8), (-2, 16, 0, 7));
        let r = PanoRect {
            u0: 3.0,
            u1: 3.0,
            r0: 8.0,
            r1: 8.0,
        };
        assert_eq!(rect_cells(&r, 16, 8), (3, 1, 7, 7));
    }
}
